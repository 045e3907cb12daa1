"""A run carried on into a longer protocol that begins as its own (``needlebench run --from``).

``paper-early`` is the first 6k steps of ``paper-train``: the same marks, evaluation episodes
and demonstrations. For an agent whose training for fewer steps is exactly the first steps of
a longer run (:attr:`~needlebench.agents.base.Agent.prefix_stable`: its step budget is only
its loop's bound), the shorter run's folder *is* the longer run's folder at that step, so it is
copied into place and resumed from there. The folder keeps where it came from
(``continued_from.json``), and the results file records it (``continued_from``).
"""

from __future__ import annotations

import shutil
from pathlib import Path

from ..agents.base import Agent, same_config
from ..agents.run_config import RunConfig, read_run_record
from ..atomic import write_json
from ..untrusted import read_json
from .digest import checkpoint_digest
from .run_dir import RunDir
from .specs import PROTOCOLS, Protocol

RECORD = "continued_from.json"
_SKIP = ("lock", ".eval-agent", ".checkpoint.tmp", ".checkpoint.old", RECORD)


def carry_on(source: str | Path, folder: RunDir, run: RunConfig, agent: Agent,
             spec: Protocol) -> dict:
    """Copy the run folder ``source`` into the empty ``folder`` of ``run`` (protocol ``spec``),
    after checking it is the same agent, config, task and seed under a protocol that begins
    ``spec``; returns the record of where it came from (written to the folder too)."""
    source = Path(source)
    if not agent.prefix_stable:
        raise ValueError(f"agent {run.agent!r}: its training depends on its step budget, so a "
                         f"shorter run of it is not the start of a {spec.id} run; train it under "
                         f"{spec.id} from the beginning (without --from)")
    saved = RunDir(source).saved() if source.is_dir() else {}
    if not saved.get("step"):
        raise ValueError(f"--from {str(source)!r} is not a run folder with a checkpoint")
    record = read_run_record(source / "checkpoint")
    short = PROTOCOLS.get(record["protocol"])
    wanted = {"agent": run.agent, "task": run.task, "seed": run.seed}
    for key, value in wanted.items():
        if record[key] != value:
            raise ValueError(f"--from {str(source)!r} is a run of {key} {record[key]!r}, not "
                             f"{value!r}")
    if saved["agent"] != run.config_hash and not same_config(
            agent.config() or run.config_dict(), record["config"], agent.compatible_fields()):
        raise ValueError(f"--from {str(source)!r} was trained with another config "
                         f"(preset {record['preset']!r}); give the same --preset and --set")
    if short is None or not short.begins(spec):
        raise ValueError(f"--from {str(source)!r} ran protocol {record['protocol']!r}, which is "
                         f"not the beginning of {spec.id!r} (same marks, episodes and "
                         "demonstrations, no more steps)")
    origin = {"protocol": short.id, "step": saved["step"],
              "checkpoint": checkpoint_digest(source / "checkpoint")}
    if folder.saved():  # the same command again: resume what it started
        if recorded(folder) == origin:
            return origin
        raise ValueError(f"{str(folder.path)!r} already holds a run not carried on from "
                         f"{str(source)!r} as it is now: rerun without --from to resume it, "
                         "or use another --out")
    shutil.copytree(source, folder.path, dirs_exist_ok=True,
                    ignore=lambda _, names: [n for n in names if n in _SKIP])
    write_json(folder.path / RECORD, origin)
    return origin


def recorded(folder: RunDir) -> dict | None:
    """Where the run in ``folder`` was carried on from (None: it started there)."""
    path = folder.path / RECORD
    return read_json(path) if path.is_file() else None
