"""Run a protocol: train an agent with evaluation marks, or evaluate a checkpoint; write results.

Evaluation belongs to the runner alone: a separate environment, its own seeds (the same
episodes at every mark), only ``agent.act``, and every episode counted. Progress (evaluations
so far) is saved next to the agent's checkpoint at every mark, so rerunning the same command
after an interruption resumes from the last mark.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Callable, Mapping

import gymnasium as gym

from ..agents.base import Agent, check_checkpoint, make_agent
from ..tasks.wrappers import VirtualClutch
from . import results
from .specs import Protocol, get_protocol


def env_factory(task: str, agent: Agent) -> Callable[[], gym.Env]:
    """Environments with the agent's observations and Virtual Clutch."""
    def make() -> gym.Env:
        env = gym.make(task, obs_mode=agent.obs_mode)
        return VirtualClutch(env, agent.h_clutch) if agent.h_clutch else env
    return make


def evaluate(agent: Agent, env: gym.Env, seeds: list[int]) -> list[dict]:
    """One episode per seed, actions from ``agent.act``; returns the per-episode records."""
    agent.bind(env)
    episodes = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        agent.reset()
        total, length, done, info = 0.0, 0, False, {}
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(obs))
            total += float(reward)
            length += 1
            done = terminated or truncated
        episodes.append({"seed": seed, "success": bool(info["is_success"]),
                         "return": round(total, 6), "length": length})
    return episodes


def _agent_record(agent: Agent, trained_steps: int | None = None) -> dict:
    import hashlib

    cfg = agent.config()
    record = {"name": agent.name, "preset": agent.preset,
              "config_hash": hashlib.sha256(json.dumps(cfg, sort_keys=True).encode())
              .hexdigest()[:12], "config": cfg}
    if trained_steps is not None:
        record["trained_steps"] = trained_steps
    return record


def _check_out_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"output directory {str(out)!r} is not writable: {exc.strerror}") from None


class _Progress:
    """tqdm bar with steps/s, last evaluation success and ETA; silent when not a TTY."""

    def __init__(self, total: int, start: int, enabled: bool) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, initial=start, unit="step", dynamic_ncols=True,
                        disable=not enabled, smoothing=0.05)

    def step(self, last_success: float | None) -> None:
        self.bar.update(1)
        if last_success is not None:
            self.bar.set_postfix(eval_success=f"{last_success:.2f}", refresh=False)

    def close(self) -> None:
        self.bar.close()


def train(agent_name: str, task: str, protocol: str | Protocol, seed: int, out: str | os.PathLike,
          preset: str | None = None, device: str | None = None,
          progress: bool | None = None) -> Path:
    """Train ``agent_name`` on ``task`` under a training protocol; returns the results file."""
    spec = protocol if isinstance(protocol, Protocol) else get_protocol(protocol)
    if not spec.trains:
        raise ValueError(f"protocol {spec.id!r} evaluates a checkpoint: use `needlebench eval`")
    if task not in gym.registry:
        raise ValueError(f"unknown task {task!r} (see `needlebench list`)")
    out = Path(out)
    _check_out_dir(out)
    agent = make_agent(agent_name, seed=seed, preset=preset, device=device)
    run_dir = out / f"{agent.name}-{task}-{spec.id}-s{seed}"
    run_dir.mkdir(exist_ok=True)
    state_file = run_dir / "progress.json"
    evaluations, start, elapsed, saved = [], 0, 0.0, {}
    if state_file.exists():  # resume from the last checkpointed mark
        saved = json.loads(state_file.read_text())
        if saved["agent"] != _agent_record(agent)["config_hash"]:
            raise ValueError(f"{str(run_dir)!r} holds a run with another config; use a new --out")
        start, elapsed = saved["step"], saved["wall_time_s"]
        evaluations = [e for e in saved["evaluations"] if e["step"] <= start]
        if start > 0:
            agent.load(run_dir / "checkpoint")
    run_env = saved.get("environment") if start else None
    run_env = run_env or results.environment()  # the code that trains, not the code at the end
    make_env = env_factory(task, agent)
    eval_env = make_env()
    seeds = spec.eval_seeds(seed)
    marks = set(spec.eval_steps())
    writer = _tensorboard(run_dir, start)
    bar = _Progress(spec.train_steps, start, sys.stderr.isatty() if progress is None else progress)
    t0 = time.perf_counter() - elapsed

    def log(step: int, scalars: Mapping[str, float] | None) -> None:
        if writer is not None:
            for key, value in (scalars or {}).items():
                writer.add_scalar(key, value, step)

    def callback(step: int, scalars: Mapping[str, float] | None = None) -> bool:
        bar.step(evaluations[-1]["success_rate"] if evaluations else None)
        log(step, scalars)
        if step not in marks:
            return False
        ev = results.evaluation(step, task, evaluate(agent, eval_env, seeds))
        evaluations.append(ev)
        log(step, {"eval/success_rate": ev["success_rate"], "eval/mean_return": ev["mean_return"]})
        if writer is not None:
            writer.flush()
        agent.save(run_dir / "checkpoint")
        results.write_atomic(state_file, {"step": step, "evaluations": evaluations,
                                          "wall_time_s": time.perf_counter() - t0,
                                          "agent": _agent_record(agent)["config_hash"],
                                          "environment": run_env})
        return True

    try:
        agent.train(make_env, spec.train_steps, callback, run_dir, start_step=start,
                    demo_steps=spec.demo_steps)
    except KeyboardInterrupt:
        bar.close()
        done = json.loads(state_file.read_text())["step"] if state_file.exists() else 0
        raise SystemExit(f"\ninterrupted: checkpoint at step {done} in {run_dir}; rerun the "
                         "same command to resume") from None
    finally:
        eval_env.close()
        if writer is not None:
            writer.close()
    bar.close()
    data = results.build(spec.id, task, _agent_record(agent), seed, seeds, evaluations,
                         time.perf_counter() - t0, run_env)
    found = results.problems(data)
    if found:
        raise RuntimeError("the run produced an invalid results file: " + "; ".join(found))
    return results.write_atomic(out / f"{run_dir.name}.json", data)


def evaluate_checkpoint(checkpoint: str | os.PathLike, protocol: str, out: str | os.PathLike,
                        device: str | None = None, seed: int | None = None) -> Path:
    """Evaluate a trained checkpoint under an evaluation protocol (transfer, robustness).

    ``seed`` (default: the training seed, from the run directory's name) picks the
    evaluation episodes and names the results file.
    """
    spec = get_protocol(protocol)
    if spec.trains:
        raise ValueError(f"protocol {spec.id!r} trains; evaluate with paper-transfer or "
                         "paper-robustness")
    checkpoint = Path(checkpoint)
    info = check_checkpoint(checkpoint, _peek_agent(checkpoint))
    out = Path(out)
    _check_out_dir(out)
    cfg = info.get("config") or {}
    if seed is None:
        import re

        found = re.search(r"-s(\d+)$", checkpoint.resolve().parent.name)
        seed = int(found.group(1)) if found else 0
    agent = make_agent(info["agent"], seed=seed, preset=cfg.get("preset"), device=device)
    agent.load(checkpoint)
    progress = checkpoint.parent / "progress.json"
    trained = json.loads(progress.read_text())["step"] if progress.exists() else 0
    train_task = _train_task(checkpoint)
    seeds = spec.eval_seeds(seed)
    t0 = time.perf_counter()
    evaluations = []
    for task in spec.eval_tasks:
        env = env_factory(task, agent)()
        evaluations.append(results.evaluation(trained, task, evaluate(agent, env, seeds)))
        env.close()
    data = results.build(spec.id, train_task, _agent_record(agent, trained), seed, seeds,
                         evaluations, time.perf_counter() - t0)
    name = f"{agent.name}-{train_task}-{spec.id}-s{seed}.json"
    return results.write_atomic(out / name, data)


def _peek_agent(checkpoint: Path) -> str:
    meta = checkpoint / "agent.json"
    if not meta.is_file():
        raise ValueError(f"{str(checkpoint)!r} is not a needlebench checkpoint (no agent.json)")
    return json.loads(meta.read_text()).get("agent", "")


def _train_task(checkpoint: Path) -> str:
    """The task a checkpoint was trained on, from its run directory's name."""
    import re

    match = re.search(r"(NeedlePick-[A-Za-z0-9-]*?-v\d+)", checkpoint.resolve().parent.name)
    return match.group(1) if match else "NeedlePick-Standard-v0"


def _tensorboard(run_dir: Path, start: int):
    """A writer for the run's scalars; a resumed run drops what was logged after ``start``."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard not installed: scalars stay in progress.json
        return None
    return SummaryWriter(str(run_dir / "tb"), purge_step=start + 1 if start else None)
