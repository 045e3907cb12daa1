"""A run's identity (:class:`RunConfig`) and its record beside every checkpoint (``run.json``).

:func:`~needlebench.agents.registry.resolve` builds a :class:`RunConfig` once; the runner names
and hashes the run from it and writes it as ``run.json`` at every mark, from which
:func:`~needlebench.agents.registry.from_checkpoint` rebuilds the agent, as SB3's ``load`` does.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..atomic import write_atomic
from ..untrusted import read_json

RUN_RECORD = "run.json"


def as_dict(config: Any) -> dict:
    """An agent config as a plain dict: ours have ``to_dict``, an outside agent's ``Config``
    is a dataclass; None (no hyperparameters) is ``{}``."""
    if config is None:
        return {}
    if isinstance(config, Mapping):
        return dict(config)
    if hasattr(config, "to_dict"):
        return config.to_dict()
    return dataclasses.asdict(config)


@dataclass(frozen=True)
class RunConfig:
    """One run's identity: the agent, its resolved config, and where and how it runs.

    ``config`` is the agent's typed config (None for agents without hyperparameters);
    ``overrides`` are the typed ``--set`` changes from the preset's (and variant's) values;
    ``spec``, the agent's spec it was resolved from (not part of its identity: never compared,
    hashed or recorded), so the run looks its agent up once.
    """

    agent: str
    config: Any = None
    preset: str = "default"
    overrides: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    task: str | None = None
    protocol: str | None = None
    device: str | None = None
    threads: int | None = None
    entry: str | None = None  # an outside agent's name as looked up (module:Class, a plugin's)
    # its agents.spec.AgentSpec (not imported here: spec.py imports this module)
    spec: Any = field(default=None, compare=False, repr=False)

    def config_dict(self) -> dict:
        return as_dict(self.config)

    def to_record(self, **extra: Any) -> dict:
        """The run's record (``run.json``): what rebuilds its agent, plus ``extra``."""
        record = {"agent": self.agent, "preset": self.preset, "seed": self.seed,
                  "config": self.config_dict(), "overrides": dict(self.overrides),
                  "task": self.task, "protocol": self.protocol}
        if self.entry is not None:
            record["entry"] = self.entry
        return {**record, **extra}

    @property
    def config_hash(self) -> str:
        text = json.dumps(self.config_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]


def write_run_record(directory: str | os.PathLike, run: RunConfig, **extra: Any) -> Path:
    """Write ``run.json``: ``run``'s identity plus ``extra`` (step, commit)."""
    return write_atomic(Path(directory) / RUN_RECORD,
                        json.dumps(run.to_record(**extra), indent=1) + "\n")


def read_run_record(directory: str | os.PathLike) -> dict:
    """A checkpoint's run record, or a clear error when it has none."""
    path = Path(directory) / RUN_RECORD
    if not path.is_file():
        raise ValueError(f"{str(directory)!r} has no {RUN_RECORD}: not a needlebench checkpoint, "
                         "or one written before run records (retrain it)")
    record = read_json(path)
    if not isinstance(record, dict):
        raise ValueError(f"{str(path)!r} is not a run record (a JSON object)")
    missing = {"agent", "preset", "seed", "config", "task", "protocol", "step"} - set(record)
    if missing:
        raise ValueError(f"{str(path)!r} lacks {', '.join(sorted(missing))}")
    kinds = {"agent": str, "preset": str, "task": str, "protocol": str, "seed": int, "step": int,
             "config": dict, "overrides": dict, "entry": str}
    for key, kind in kinds.items():
        value = record.get(key, {"overrides": {}, "entry": ""}.get(key))
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ValueError(f"{str(path)!r}: {key} must be a {kind.__name__}, got {value!r}")
    if record["seed"] < 0 or record["step"] < 0:
        raise ValueError(f"{str(path)!r}: seed and step must be non-negative")
    return record
