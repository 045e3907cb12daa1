"""Results files: building, validating (schema and internal consistency) and atomic writing.

The per-episode records are the truth; every aggregate in a file must be recomputable from
them, and :func:`problems` lists each disagreement.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import time
from functools import lru_cache
from pathlib import Path
from typing import Any

from .specs import PROTOCOLS

SCHEMA_VERSION = 1
SCHEMA_PATH = Path(__file__).with_name("results.schema.json")
_TOL = 1e-9


@lru_cache(maxsize=1)
def schema() -> dict:
    return json.loads(SCHEMA_PATH.read_text())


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


def _git() -> dict:
    root = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                text=True, timeout=10).stdout.strip() or None
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                    cwd=root, capture_output=True, text=True,
                                    timeout=10).stdout.strip()) if commit else None
    except (OSError, subprocess.SubprocessError):
        commit, dirty = None, None
    return {"commit": commit, "dirty": dirty}


def environment() -> dict[str, Any]:
    """Hardware, versions and git state for a results file."""
    import needlebench

    try:
        import torch

        torch_version = torch.__version__
        gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    except ImportError:
        torch_version, gpu = None, None
    return {
        "hardware": {"machine": platform.machine(), "processor": platform.processor(),
                     "cpu_count": os.cpu_count(), "gpu": gpu},
        "versions": {"python": platform.python_version(), "needlebench": needlebench.__version__,
                     "torch": torch_version},
        "git": _git(),
    }


def build(protocol: str, task: str, agent: dict, train_seed: int, eval_seeds: list[int],
          evaluations: list[dict], wall_time_s: float, env: dict | None = None) -> dict:
    """A results object; ``env`` is :func:`environment` taken when the run started."""
    return {
        "schema_version": SCHEMA_VERSION, "protocol": protocol,
        "task": {"id": task, "version": task.rsplit("-", 1)[-1]},
        "agent": agent, "seeds": {"train": train_seed, "eval": eval_seeds},
        "evaluations": evaluations, "summary": summary(evaluations),
        "wall_time_s": round(wall_time_s, 3), **(env or environment()),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= _TOL * max(1.0, abs(b))


def _non_finite(obj, path: str = "") -> list[str]:
    if isinstance(obj, float) and not math.isfinite(obj):
        return [f"{path or 'value'} is {obj}"]
    if isinstance(obj, dict):
        return [p for k, v in obj.items() for p in _non_finite(v, f"{path}.{k}" if path else k)]
    if isinstance(obj, list):
        return [p for i, v in enumerate(obj) for p in _non_finite(v, f"{path}[{i}]")]
    return []


def problems(data: Any) -> list[str]:
    """Every problem with a results object, one line each (empty: valid)."""
    from jsonschema import Draft202012Validator

    from ..tasks.registry import TASKS

    if not isinstance(data, dict):
        return [f"a results file is a JSON object, got {type(data).__name__}"]
    found = _non_finite(data)
    for err in sorted(Draft202012Validator(schema()).iter_errors(data), key=lambda e: e.path):
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        found.append(f"schema: {where}: {err.message}")
    if found:
        return found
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
    if spec is not None:
        if spec.trains:
            steps = [ev["step"] for ev in evals]
            if steps != spec.eval_steps()[:len(steps)] or len(steps) != len(spec.eval_steps()):
                found.append(f"evaluation steps {steps} do not follow protocol {spec.id!r} "
                             f"(every {spec.eval_every} up to {spec.train_steps})")
            if any(ev["task"] != task for ev in evals):
                found.append(f"a training protocol evaluates on its task {task!r} only")
        elif sorted(ev["task"] for ev in evals) != sorted(spec.eval_tasks):
            found.append(f"protocol {spec.id!r} evaluates on {list(spec.eval_tasks)}, "
                         f"the file has {[ev['task'] for ev in evals]}")
        if any(ev["n_episodes"] != spec.eval_episodes for ev in evals):
            found.append(f"protocol {spec.id!r} needs {spec.eval_episodes} episodes per evaluation")
    if not found:
        expect = summary(evals)
        for key, value in expect.items():
            if not _close(data["summary"][key], value):
                found.append(f"summary.{key} is {data['summary'][key]} but the episodes give {value}")
    return found


def load(path: str | os.PathLike) -> Any:
    try:
        return json.loads(Path(path).read_text(), parse_constant=lambda c: float(c))
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{str(path)!r} is not valid JSON: {exc}") from None


def write_atomic(path: str | os.PathLike, data: Any) -> Path:
    """Write JSON to ``path`` through a temporary file and a rename (never half-written)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
