"""Results files: building, parsing, validating (schema and internal consistency), writing.

The per-episode records are the truth; every aggregate in a file must be recomputable from
them, and :func:`problems` lists each disagreement and every episode the task could not
have produced (:mod:`.plausible`).
"""

from __future__ import annotations

import json
import math
import os
import time
from datetime import datetime
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..atomic import write_json as write_json  # results.write_json: runs and tests call it here
from ..tasks.fsm import HORIZON
from ..untrusted import NAME  # names, presets, protocol and task ids, override keys
from ..untrusted import loads as loads  # results.loads: the leaderboard parses with it
from .environment import environment
from .plausible import episode_problem
from .specs import PROTOCOLS
from .supervision import problem as _supervision_problem
from .supervision import supervision as supervision  # results.supervision(agent_record)

SCHEMA_VERSION = 1
SCHEMA_PATH = Path(__file__).with_name("results.schema.json")
_TOL = 1e-9
MAX_DEPTH = 32  # nesting levels (a results file needs 5; free-form ``config`` gets the rest)
MAX_PROBLEMS = 50
CREATED_RANGE = (datetime(2020, 1, 1), datetime(2100, 1, 1))  # created_utc, UTC


@lru_cache(maxsize=1)
def schema() -> dict:
    return json.loads(SCHEMA_PATH.read_text())


@lru_cache(maxsize=1)
def _validator():
    """The schema's validator, for which an integer is an ``int`` (``7.0`` and ``1e2`` are not)."""
    from jsonschema import Draft202012Validator, validators

    checker = Draft202012Validator.TYPE_CHECKER.redefine(
        "integer", lambda _, x: isinstance(x, int) and not isinstance(x, bool))
    return validators.extend(Draft202012Validator, type_checker=checker)(schema())


def evaluation(step: int, task: str, episodes: list[dict]) -> dict:
    n = len(episodes)
    return {"step": step, "task": task, "episodes": episodes, "n_episodes": n,
            "success_rate": sum(e["success"] for e in episodes) / n,
            "mean_return": sum(e["return"] for e in episodes) / n}


def summary(evaluations: list[dict]) -> dict:
    rates = [e["success_rate"] for e in evaluations]
    return {"final_success_rate": rates[-1], "best_success_rate": max(rates),
            "total_episodes": sum(e["n_episodes"] for e in evaluations),
            "total_successes": sum(sum(x["success"] for x in e["episodes"]) for e in evaluations)}


def build(protocol: str, task: str, agent: dict, train_seed: int, eval_seeds: list[int],
          evaluations: list[dict], wall_time_s: float, env: dict | None = None,
          checkpoint: dict | None = None, stopped_at: int | None = None,
          continued_from: dict | None = None) -> dict:
    """A results object; ``env`` is :func:`environment` taken when the run started,
    ``checkpoint`` the evaluated checkpoint's :func:`~.digest.checkpoint_digest` (optional),
    ``stopped_at`` the mark a training run stopped at before its protocol's end (``run
    --until``), ``continued_from`` the shorter run it was carried on from (``run --from``)."""
    extra = {"stopped_at": stopped_at} if stopped_at else {}
    if continued_from:
        extra["continued_from"] = continued_from
    return {
        "schema_version": SCHEMA_VERSION, "protocol": protocol,
        "task": {"id": task, "version": task.rsplit("-", 1)[-1]},
        "agent": agent, **({"checkpoint": checkpoint} if checkpoint else {}),
        "seeds": {"train": train_seed, "eval": eval_seeds},
        "evaluations": evaluations, "summary": summary(evaluations), **extra,
        "wall_time_s": round(wall_time_s, 3), **(env or environment()),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= _TOL * max(1.0, abs(b))


def _key(key: str) -> str:
    """A JSON key as it may appear in a problem line: plain, or quoted, escaped and cut."""
    if NAME.fullmatch(key):
        return key
    return json.dumps(key if len(key) <= 40 else key[:40] + "...")


def _walk(data: Any) -> tuple[list[str], bool]:
    """(non-finite numbers and over-deep nesting, whether anything is nested too deeply).

    Iterative, so no input can exhaust the interpreter's stack.
    """
    found, deep = [], False
    stack = [(data, "", 0)]
    while stack:
        obj, path, depth = stack.pop()
        if isinstance(obj, float) and not math.isfinite(obj):
            found.append(f"{path or 'value'} is {obj}")
        elif isinstance(obj, (dict, list)):
            if depth >= MAX_DEPTH:
                found.append(f"{path or 'value'} is nested more than {MAX_DEPTH} levels deep")
                deep = True
                continue
            items = ([(f"{path}.{_key(str(k))}" if path else _key(str(k)), v)
                      for k, v in obj.items()]
                     if isinstance(obj, dict) else
                     [(f"{path}[{i}]", v) for i, v in enumerate(obj)])
            stack.extend((v, p, depth + 1) for p, v in reversed(items))
    return found, deep


def _created_problem(text: str) -> str | None:
    """``created_utc`` (its form is the schema's) is a real time within :data:`CREATED_RANGE`."""
    try:
        when = datetime.strptime(text[:19], "%Y-%m-%dT%H:%M:%S")
    except ValueError:
        return f"created_utc {text!r} is not a valid date and time"
    if not CREATED_RANGE[0] <= when < CREATED_RANGE[1]:
        return (f"created_utc {text!r} is outside {CREATED_RANGE[0]:%Y-%m-%d} .. "
                f"{CREATED_RANGE[1]:%Y-%m-%d}")
    return None


def _cut(text: str, limit: int = 200) -> str:
    """``text``, its middle cut to keep it under ``limit`` characters (both ends say most)."""
    return text if len(text) <= limit else f"{text[:limit // 2]}...{text[-limit // 2:]}"


def problems(data: Any) -> list[str]:
    """Every problem with a results object, one line each (empty: valid).

    At most :data:`MAX_PROBLEMS` lines; nesting deeper than :data:`MAX_DEPTH` stops the check.
    """
    found = _problems(data)
    if len(found) > MAX_PROBLEMS:
        found = found[:MAX_PROBLEMS] + [f"... and {len(found) - MAX_PROBLEMS} more problems"]
    return found


def _problems(data: Any) -> list[str]:
    from ..tasks.registry import DEFAULT_TASK, TASKS

    if not isinstance(data, dict):
        return [f"a results file is a JSON object, got {type(data).__name__}"]
    found, deep = _walk(data)
    if deep:
        return found
    for err in sorted(_validator().iter_errors(data), key=lambda e: e.path):
        where = "/".join(_key(str(p)) for p in err.absolute_path) or "(top level)"
        found.append(f"schema: {where}: {_cut(err.message)}")
    if found:
        return found
    for line in (_created_problem(data["created_utc"]), _supervision_problem(data["agent"])):
        if line:
            found.append(line)
    spec = PROTOCOLS.get(data["protocol"])
    if spec is None:
        found.append(f"unknown protocol {data['protocol']!r}")
    task = data["task"]["id"]
    if task not in TASKS:
        found.append(f"unknown task {task!r}")
    elif task.rsplit("-", 1)[-1] != data["task"]["version"]:
        found.append(f"task version {data['task']['version']!r} does not match {task!r}")
    evals = data["evaluations"]
    for i, ev in enumerate(evals):
        eps = ev["episodes"]
        if ev["n_episodes"] != len(eps):
            found.append(f"evaluations[{i}]: n_episodes {ev['n_episodes']} but {len(eps)} episodes")
        rate = sum(e["success"] for e in eps) / len(eps)
        if not _close(ev["success_rate"], rate):
            found.append(f"evaluations[{i}]: success_rate {ev['success_rate']} but the episodes "
                         f"give {rate}")
        ret = sum(e["return"] for e in eps) / len(eps)
        if not _close(ev["mean_return"], ret):
            found.append(f"evaluations[{i}]: mean_return {ev['mean_return']} but the episodes "
                         f"give {ret}")
        seeds = [e["seed"] for e in eps]
        if len(set(seeds)) != len(seeds):
            found.append(f"evaluations[{i}]: repeated episode seeds")
        if sorted(seeds) != sorted(data["seeds"]["eval"]):
            found.append(f"evaluations[{i}]: episode seeds differ from seeds.eval")
        found.extend(_implausible(i, ev, TASKS))
    if spec is not None:
        train = data["seeds"]["train"]
        if data["seeds"]["eval"] != spec.eval_seeds(train):
            expect = spec.eval_seeds(train)
            found.append(f"seeds.eval are not protocol {spec.id!r}'s evaluation seeds for "
                         f"seeds.train {train} ({expect[0]} .. {expect[-1]}, in order)")
        if spec.trains:
            found.extend(_steps_problems(data, spec))
            if any(ev["task"] != task for ev in evals):
                found.append(f"a training protocol evaluates on its task {task!r} only")
        elif sorted(ev["task"] for ev in evals) != sorted(
                wanted := spec.tasks_for(task if task in TASKS else DEFAULT_TASK)):
            found.append(f"protocol {spec.id!r} evaluates on {list(wanted)}, "
                         f"the file has {_cut(str([ev['task'] for ev in evals]))}")
        elif "stopped_at" in data or "continued_from" in data:
            found.append(f"protocol {spec.id!r} evaluates a checkpoint: a file of it is never "
                         "stopped early or continued")
        if any(ev["n_episodes"] != spec.eval_episodes for ev in evals):
            found.append(f"protocol {spec.id!r} needs {spec.eval_episodes} episodes per evaluation")
    if not found:
        expect = summary(evals)
        for key, value in expect.items():
            if not _close(data["summary"][key], value):
                found.append(f"summary.{key} is {data['summary'][key]} but the episodes give {value}")
    return found


def _steps_problems(data: dict, spec: Any) -> list[str]:
    """A training file's marks are its protocol's, up to its end or to ``stopped_at`` (a mark
    before the end); ``continued_from`` names a protocol that begins this one, no longer."""
    found, marks = [], spec.eval_steps()
    end = data.get("stopped_at", spec.train_steps)
    if "stopped_at" in data and end not in marks[:-1]:
        found.append(f"stopped_at {end} is not a mark of protocol {spec.id!r} before its end "
                     f"({spec.train_steps})")
        end = spec.train_steps
    steps = [ev["step"] for ev in data["evaluations"]]
    wanted = [m for m in marks if m <= end]
    if steps != wanted:
        upto = f"stopped at {end}" if end < spec.train_steps else f"up to {spec.train_steps}"
        found.append(f"evaluation steps {_cut(str(steps))} do not follow protocol {spec.id!r} "
                     f"(every {spec.eval_every}, {upto})")
    origin = data.get("continued_from")
    if origin is not None:
        short = PROTOCOLS.get(origin["protocol"])
        if short is None or not short.begins(spec) or origin["step"] > min(short.train_steps, end):
            found.append(f"continued_from: protocol {origin['protocol']!r} at step "
                         f"{origin['step']} is not a beginning of {spec.id!r}")
    return found


def _implausible(i: int, ev: dict, tasks: dict[str, dict]) -> list[str]:
    """One line naming the first episode of ``ev`` the task cannot produce (and how many more)."""
    horizon = tasks.get(ev["task"], {}).get("horizon", HORIZON)
    bad = [(e["seed"], line) for e in ev["episodes"]
           if (line := episode_problem(e, horizon)) is not None]
    if not bad:
        return []
    more = f" (and {len(bad) - 1} more episodes of this evaluation)" if len(bad) > 1 else ""
    return [f"evaluations[{i}] (step {ev['step']}, task {_key(ev['task'])}): episode seed "
            f"{bad[0][0]} is implausible: {bad[0][1]}{more}"]


def load(path: str | os.PathLike) -> Any:
    """:func:`loads` of a file; a :class:`ValueError` naming the file for any failure."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc}") from None
    try:
        return loads(text)
    except ValueError as exc:
        raise ValueError(f"{str(path)!r} is {exc}") from None
