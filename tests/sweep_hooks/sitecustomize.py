"""Tests only: loaded at start-up by every Python process whose ``PYTHONPATH`` holds this
folder (``tests/test_sweep.py`` puts it there for the local Ray it starts, whose workers
inherit it).

With ``$NEEDLEBENCH_SWEEP_TEST_KILL`` a folder, every checkpointed mark of a run appends
``pid step`` to ``<folder>/<run>.log``, and a run with ``<folder>/<run>.kill`` SIGKILLs its own
worker right after that mark (once: the flag file is removed first).
"""

import os

KILL_ENV = "NEEDLEBENCH_SWEEP_TEST_KILL"


def _install(folder: str) -> None:
    import signal
    from pathlib import Path

    from needlebench.protocols import results

    write_json = results.write_json

    def hooked(path, data):
        written = write_json(path, data)
        path = Path(path)
        if path.name == "progress.json":
            with open(Path(folder) / f"{path.parent.name}.log", "a") as log:
                log.write(f"{os.getpid()} {data['step']}\n")
            flag = Path(folder) / f"{path.parent.name}.kill"
            if flag.exists():
                flag.unlink()
                os.kill(os.getpid(), signal.SIGKILL)
        return written

    results.write_json = hooked


if os.environ.get(KILL_ENV):
    _install(os.environ[KILL_ENV])
