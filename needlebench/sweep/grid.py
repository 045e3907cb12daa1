"""A sweep's grid: agents × tasks × seeds under one training protocol, then evaluations.

Everything is checked here, on the driver, before Ray starts: agent, task, protocol and
preset names, seeds. Each cell is a :class:`Job` named like the runner names its files.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..tasks.registry import DEFAULT_TASK

KEYS = ("agents", "tasks", "seeds", "protocol", "preset", "presets", "evaluate")


@dataclass(frozen=True)
class Job:
    """One Ray task: a training run, or an evaluation of that run's checkpoint."""

    agent: str
    task: str
    seed: int
    train_protocol: str
    preset: str | None = None
    evaluation: str | None = None  # an evaluation protocol; None: the training run itself

    @property
    def protocol(self) -> str:
        return self.evaluation or self.train_protocol

    @property
    def run_name(self) -> str:
        """The training run's directory under ``out`` (the runner's naming; a sweep sets no
        overrides)."""
        from ..protocols.names import run_name

        return run_name(self.agent, self.task, self.train_protocol, self.seed)

    @property
    def name(self) -> str:
        """The results file's stem (the runner's naming)."""
        from ..protocols.names import run_name

        return run_name(self.agent, self.task, self.train_protocol, self.seed,
                        evaluation=self.evaluation)


MAX_SEEDS = 10_000


def parse_seeds(value: str | int | Iterable[int]) -> tuple[int, ...]:
    """``"0-4"``, ``"0,2,5"``, ``"0-2,7"``, an int or a list of ints; sorted, no repeats."""
    if isinstance(value, bool):
        raise ValueError(f"bad seeds {value!r}")
    if isinstance(value, int):
        items: list[int] = [value]
    elif isinstance(value, str):
        items = []
        for part in value.replace(" ", "").split(","):
            match = re.fullmatch(r"(\d{1,10})(?:-(\d{1,10}))?", part)
            if not match or (match[2] and int(match[2]) < int(match[1])):
                raise ValueError(f"bad seeds {value!r}: use e.g. 0-4, 0,2,5 or 0-2,7")
            first, last = int(match[1]), int(match[2] or match[1])
            if last - first >= MAX_SEEDS:
                raise ValueError(f"bad seeds {value!r}: at most {MAX_SEEDS} seeds")
            items += range(first, last + 1)
    elif isinstance(value, (list, tuple)):
        items = list(value)
        if any(isinstance(s, bool) or not isinstance(s, int) for s in items):
            raise ValueError(f"bad seeds {value!r}: non-negative integers only")
    else:
        raise ValueError(f"bad seeds {value!r}: a string such as 0-4, an integer or a list")
    if not items:
        raise ValueError("no seeds given")
    if len(set(items)) > MAX_SEEDS or not all(0 <= s < 2**31 for s in items):
        raise ValueError(f"bad seeds {value!r}: at most {MAX_SEEDS}, each in [0, 2**31)")
    return tuple(sorted(set(items)))


def _names(value: str | Iterable[str], what: str) -> tuple[str, ...]:
    if not isinstance(value, (str, list, tuple)):
        raise ValueError(f"bad {what} {value!r}: a name or a list of names")
    items = value.split(",") if isinstance(value, str) else list(value)
    if not all(isinstance(s, str) for s in items) or not any(s.strip() for s in items):
        raise ValueError(f"bad {what} {value!r}: a name or a list of names")
    return tuple(dict.fromkeys(s.strip() for s in items if s.strip()))


def parse_presets(value: str) -> tuple[str | None, dict[str, str]]:
    """``"small"`` (every agent) and/or ``"dreamerfd=small,ppo=tiny"`` (per agent)."""
    default, per_agent = None, {}
    for item in filter(None, (s.strip() for s in value.split(","))):
        agent, sep, name = item.partition("=")
        if sep:
            per_agent[agent.strip()] = name.strip()
        else:
            default = item
    return default, per_agent


@dataclass(frozen=True)
class Grid:
    """Agents × tasks × seeds under ``protocol``; ``evaluate`` runs on every checkpoint.

    Once checked, ``presets`` holds the preset of each agent that gets one.
    """

    agents: tuple[str, ...]
    tasks: tuple[str, ...] = (DEFAULT_TASK,)
    seeds: tuple[int, ...] = (0,)
    protocol: str = "quick-train"
    preset: str | None = None  # the preset of every agent that has it (None: their default)
    presets: Mapping[str, str] = field(default_factory=dict)  # per agent, over ``preset``
    evaluate: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        import gymnasium as gym

        from ..agents.outside import is_entry
        from ..agents.registry import check_agent
        from ..protocols.specs import get_protocol

        set_ = object.__setattr__  # normalise the frozen fields once
        set_(self, "agents", _names(self.agents, "agents"))
        set_(self, "tasks", _names(self.tasks, "tasks"))
        set_(self, "seeds", parse_seeds(self.seeds))
        set_(self, "evaluate", _names(self.evaluate, "evaluate") if self.evaluate else ())
        for key in ("protocol", "preset"):
            if not isinstance(getattr(self, key), (str, type(None))):
                raise ValueError(f"bad {key} {getattr(self, key)!r}: one name")
        for agent in self.agents:
            if is_entry(agent):
                raise ValueError(f"sweep: name outside agent {agent!r} by its entry point "
                                 "(package.module:ClassName is for run and eval)")
        specs = {agent: check_agent(agent) for agent in self.agents}
        for task in self.tasks:
            if task not in gym.registry:
                raise ValueError(f"unknown task {task!r} (see `needlebench list`)")
        if not get_protocol(self.protocol).trains:
            raise ValueError(f"protocol {self.protocol!r} does not train; put it in evaluate")
        for name in self.evaluate:
            if get_protocol(name).trains:
                raise ValueError(f"evaluate takes evaluation protocols, {name!r} trains")
        for agent, name in self.presets.items():
            if agent not in self.agents:
                raise ValueError(f"preset given for agent {agent!r}, which is not in the sweep")
            check_agent(agent, name)
        having = [a for a in self.agents if self.preset in specs[a].presets]
        if self.preset is not None and not having:
            has = "; ".join(f"{a} has {', '.join(specs[a].presets) or 'none'}" for a in self.agents)
            raise ValueError(f"unknown preset {self.preset!r} for the sweep's agents: {has}")
        set_(self, "presets", {**{a: self.preset for a in having}, **self.presets})

    def train_jobs(self) -> list[Job]:
        return [Job(a, t, s, self.protocol, self.presets.get(a))
                for a in self.agents for t in self.tasks for s in self.seeds]

    def eval_jobs(self, run: Job) -> list[Job]:
        return [Job(run.agent, run.task, run.seed, run.train_protocol, run.preset, e)
                for e in self.evaluate]


def read_grid(path: str | Path) -> dict[str, Any]:
    """A TOML grid file as :class:`Grid` keyword arguments (unknown keys are refused)."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # Python 3.10: the [sweep] extra installs tomli
        import tomli as tomllib
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ValueError(f"cannot read grid {str(path)!r}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"grid {str(path)!r} is not valid TOML: {exc}") from None
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise ValueError(f"grid {str(path)!r}: unknown keys {unknown}; use {', '.join(KEYS)}")
    if "presets" in data and not isinstance(data["presets"], dict):
        raise ValueError(f"grid {str(path)!r}: presets is a table of agent = preset")
    return data
