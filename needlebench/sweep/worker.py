"""What one Ray task does: set torch's threads, then call the runner (no other training path).

The results file comes back as text, so the driver writes it into its own ``out`` whichever
node ran the job; checkpoints stay in the worker's ``out`` (shared storage on a cluster).
"""

from __future__ import annotations

import os
import signal
import socket
from pathlib import Path

from .grid import Job

KILL_ENV = "NEEDLEBENCH_SWEEP_TEST_KILL"  # tests only, see _kill_hook


def run_job(job: Job, out: str, device: str | None, threads: int, board=None) -> dict:
    """Run ``job`` with the runner; returns the results file's name, text and node."""
    node = socket.gethostname()
    if board is not None:
        board.started.remote(job.name, node)
    import torch

    torch.set_num_threads(threads)
    _kill_hook()
    from ..protocols import runner

    if job.evaluation is None:
        path = runner.train(job.agent, job.task, job.train_protocol, job.seed, out,
                            preset=job.preset, device=device, progress=False)
    else:
        path = runner.evaluate_checkpoint(Path(out) / job.run_name / "checkpoint",
                                          job.evaluation, out, device=device)
    return {"file": path.name, "text": path.read_text(), "node": node}


def _kill_hook() -> None:
    """Tests only: with ``$NEEDLEBENCH_SWEEP_TEST_KILL`` a folder, every checkpointed mark of
    a run appends ``pid step`` to ``<folder>/<run>.log``, and a run with ``<folder>/<run>.kill``
    SIGKILLs its own worker right after that mark (once: the flag file is removed first)."""
    folder = os.environ.get(KILL_ENV)
    from ..protocols import results

    if not folder or getattr(results.write_json, "kill_hook", False):
        return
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

    hooked.kill_hook = True
    results.write_json = hooked
