"""Run a protocol: train an agent with evaluation marks, or evaluate a checkpoint; write results.

Evaluation belongs to the runner alone: a separate environment, its own seeds (the same
episodes at every mark), only ``agent.act``, and every episode counted. At every mark the
agent's checkpoint, its run record (``run.json``) and the progress so far are saved, so
rerunning the same command after an interruption resumes from the last mark. A run holds an
exclusive lock on its directory: a second run into the same directory is refused. A results
file records the digest of the checkpoint it evaluated (:mod:`.digest`; a training run's is its
final checkpoint's).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import logging
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

import gymnasium as gym

from ..agents.base import Agent, agent_specs, make_agent, read_run_record, write_run_record
from ..tasks.wrappers import VirtualClutch
from . import results
from .digest import checkpoint_digest
from .specs import PROTOCOLS, Protocol, get_protocol

log = logging.getLogger(__name__)


def env_factory(task: str, agent: Agent, **kwargs: Any) -> Callable[[], gym.Env]:
    """Environments with the agent's observations and Virtual Clutch (``kwargs``: more
    arguments of the env, e.g. ``render_mode``)."""
    def make() -> gym.Env:
        env = gym.make(task, obs_mode=agent.obs_mode, **kwargs)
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


def _config_hash(agent: Agent) -> str:
    return hashlib.sha256(json.dumps(agent.config(), sort_keys=True).encode()).hexdigest()[:12]


def _agent_record(agent: Agent, trained_steps: int | None = None) -> dict:
    record = {"name": agent.name, "preset": agent.preset, "config_hash": _config_hash(agent),
              "config": agent.config(), "overrides": agent.overrides,
              "supervision": agent.supervision}
    if trained_steps is not None:
        record["trained_steps"] = trained_steps
    return record


def check_device(device: str | None) -> None:
    """Refuse a torch device that does not parse or is not present on this machine."""
    if device is None:
        return
    import torch

    try:
        kind = torch.device(device).type
    except (RuntimeError, TypeError):
        raise ValueError(f"unknown torch device {device!r} (e.g. cpu, cuda, cuda:1)") from None
    if kind == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {device!r} asked for, but CUDA is not available here")
    if kind == "mps" and not torch.backends.mps.is_available():
        raise ValueError(f"device {device!r} asked for, but MPS is not available here")
    if kind not in ("cpu", "cuda", "mps"):
        raise ValueError(f"device {device!r} is not supported (cpu, cuda or mps)")


def _check_out_dir(out: str | os.PathLike) -> Path:
    if not str(out).strip():
        raise ValueError("output directory is empty: give --out a directory")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output directory {str(out)!r} is a file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"output directory {str(out)!r} is not writable: {exc.strerror}") from None
    return out


@contextlib.contextmanager
def _locked(run_dir: Path) -> Iterator[None]:
    """An exclusive lock on ``run_dir`` for as long as the run lasts (released if it dies)."""
    import fcntl

    path = run_dir / "lock"
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise ValueError(f"{str(run_dir)!r} is in use by process {holder}: wait for it to "
                             "finish or use another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)  # closing releases the lock


class _Progress:
    """A tqdm bar (steps/s, last evaluation success, ETA) on a terminal, and the run's phase
    lines (``needlebench`` loggers: demonstrations, pretraining, training, evaluations), above
    the bar on a terminal and one per line without one."""

    def __init__(self, total: int, start: int, bar: bool, lines: bool) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, initial=start, unit="step", dynamic_ncols=True,
                        disable=not bar, smoothing=0.05)
        self.logger, self.handler = logging.getLogger("needlebench"), None
        if lines:
            write = tqdm.write if bar else (lambda m: print(m, file=sys.stderr, flush=True))
            self.handler = _Lines(write)
            self.level = self.logger.level
            self.logger.addHandler(self.handler)
            self.logger.setLevel(logging.INFO)

    def step(self, last_success: float | None) -> None:
        self.bar.update(1)
        if last_success is not None:
            self.bar.set_postfix(eval_success=f"{last_success:.2f}", refresh=False)

    def close(self) -> None:
        self.bar.close()
        if self.handler is not None:
            self.logger.removeHandler(self.handler)
            self.logger.setLevel(self.level)
            self.handler = None


class _Lines(logging.Handler):
    def __init__(self, write: Callable[[str], Any]) -> None:
        super().__init__(logging.INFO)
        self.write = write

    def emit(self, record: logging.LogRecord) -> None:
        self.write(f"[{time.strftime('%H:%M:%S')}] {record.getMessage()}")


def run_name(agent: str, task: str, protocol: str, seed: int, config_hash: str | None = None,
             evaluation: str | None = None) -> str:
    """A run's directory and results-file stem: ``<agent>-<task>-<protocol>-s<seed>``, then
    ``-<config hash>`` for a run with overrides, then ``-<evaluation protocol>`` for an
    evaluation of its checkpoint."""
    parts = [f"{agent}-{task}-{protocol}-s{seed}", config_hash, evaluation]
    return "-".join(p for p in parts if p)


def run_dir_name(agent: Agent, task: str, protocol: str, seed: int,
                 evaluation: str | None = None) -> str:
    """:func:`run_name` of ``agent``'s run (its config hash when it has overrides)."""
    return run_name(agent.name, task, protocol, seed,
                    _config_hash(agent) if agent.overrides else None, evaluation)


def train(agent_name: str, task: str, protocol: str | Protocol, seed: int, out: str | os.PathLike,
          preset: str | None = None, device: str | None = None,
          progress: bool | None = None, overrides: Mapping[str, Any] | None = None) -> Path:
    """Train ``agent_name`` on ``task`` under a training protocol; returns the results file.

    ``preset`` defaults to the protocol's (``smoke``) where the agent has it, else the agent's
    own default. ``overrides`` change hyperparameters of the preset (``--set key=value``).
    ``progress``: None shows a bar on a terminal and phase lines always; False is silent.
    """
    spec = protocol if isinstance(protocol, Protocol) else get_protocol(protocol)
    if not spec.trains:
        raise ValueError(f"protocol {spec.id!r} evaluates a checkpoint: use `needlebench eval`")
    if task not in gym.registry:
        raise ValueError(f"unknown task {task!r} (see `needlebench list`)")
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**31:
        raise ValueError(f"seed must be an integer in [0, 2**31), got {seed!r}")
    check_device(device)
    out = _check_out_dir(out)
    specs = agent_specs()
    if preset is None and agent_name in specs and spec.preset in specs[agent_name].presets:
        preset = spec.preset
    agent = make_agent(agent_name, seed=seed, preset=preset, device=device, overrides=overrides)
    run_dir = out / run_dir_name(agent, task, spec.id, seed)
    run_dir.mkdir(exist_ok=True)
    with _locked(run_dir):
        return _train(agent, task, spec, seed, out, run_dir, progress)


def _train(agent: Agent, task: str, spec: Protocol, seed: int, out: Path, run_dir: Path,
           progress: bool | None) -> Path:
    state_file = run_dir / "progress.json"
    final, old = run_dir / "checkpoint", run_dir / ".checkpoint.old"
    if old.exists() and not final.exists():  # killed between the two renames of a save
        os.replace(old, final)
    evaluations, start, elapsed, saved = [], 0, 0.0, {}
    if state_file.exists():  # resume from the last checkpointed mark
        saved = json.loads(state_file.read_text())
        if saved["agent"] != _config_hash(agent):
            raise ValueError(f"{str(run_dir)!r} holds a run with another config; use a new --out")
        start, elapsed = saved["step"], saved["wall_time_s"]
        evaluations = [e for e in saved["evaluations"] if e["step"] <= start]
        if start > 0:
            if read_run_record(run_dir / "checkpoint")["step"] != start:
                raise ValueError(f"{str(run_dir)!r}: its checkpoint is not of step {start}, "
                                 "the progress file's; use a new --out")
            agent.load(run_dir / "checkpoint")
    run_env = saved.get("environment") if start else None
    run_env = run_env or results.environment()  # the code that trains, not the code at the end
    make_env = env_factory(task, agent)
    eval_env = make_env()
    seeds = spec.eval_seeds(seed)
    marks = set(spec.eval_steps())
    writer = _tensorboard(run_dir, start)
    bar = _Progress(spec.train_steps, start, sys.stderr.isatty() if progress is None else progress,
                    progress is not False)
    log.info("%s (%s) on %s, %s, seed %d: steps %d to %d -> %s", agent.name, agent.preset, task,
             spec.id, seed, start, spec.train_steps, run_dir)
    t0 = time.perf_counter() - elapsed

    def write(step: int, scalars: Mapping[str, float] | None) -> None:
        for key, value in (scalars or {}).items():
            writer.add_scalar(key, value, step)

    def callback(step: int, scalars: Mapping[str, float] | None = None) -> bool:
        bar.step(evaluations[-1]["success_rate"] if evaluations else None)
        write(step, scalars)
        if step not in marks:
            return False
        ev = results.evaluation(step, task, evaluate(agent, eval_env, seeds))
        evaluations.append(ev)
        log.info("step %d: evaluation success %.2f over %d episodes", step, ev["success_rate"],
                 ev["n_episodes"])
        write(step, {"eval/success_rate": ev["success_rate"], "eval/mean_return": ev["mean_return"]})
        writer.flush()
        _save_checkpoint(run_dir, agent, task=task, protocol=spec.id, step=step,
                         commit=run_env.get("git", {}).get("commit"))
        results.write_json(state_file, {"step": step, "evaluations": evaluations,
                                        "wall_time_s": time.perf_counter() - t0,
                                        "agent": _config_hash(agent), "environment": run_env})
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
        writer.close()
        bar.close()
    data = results.build(spec.id, task, _agent_record(agent), seed, seeds, evaluations,
                         time.perf_counter() - t0, run_env,
                         checkpoint_digest(final) if final.is_dir() else None)
    return _write_results(out / f"{run_dir.name}.json", data)


def _write_results(path: Path, data: dict) -> Path:
    """Write a results file the runner built, after checking it (a failure is a bug here)."""
    found = results.problems(data)
    if found:
        raise RuntimeError(f"the run produced an invalid results file {path.name}: "
                           + "; ".join(found))
    return results.write_json(path, data)


def _save_checkpoint(run_dir: Path, agent: Agent, **run: Any) -> None:
    """The agent and its run record as one unit: written beside, then renamed into place."""
    import shutil

    final, tmp, old = (run_dir / n for n in ("checkpoint", ".checkpoint.tmp", ".checkpoint.old"))
    shutil.rmtree(tmp, ignore_errors=True)
    agent.save(tmp)
    write_run_record(tmp, agent, **run)
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


def evaluate_checkpoint(checkpoint: str | os.PathLike, protocol: str, out: str | os.PathLike,
                        device: str | None = None) -> Path:
    """Evaluate a trained checkpoint under an evaluation protocol (transfer, robustness).

    The agent, its config, training task, protocol and seed come from the checkpoint's
    ``run.json``; the training seed picks the evaluation episodes (the protocol's seeds for
    it, as for every results file). The file is ``<training run>-<protocol>.json``.
    """
    spec = get_protocol(protocol)
    if spec.trains:
        raise ValueError(f"protocol {spec.id!r} trains; evaluate with one of "
                         + ", ".join(p.id for p in PROTOCOLS.values() if not p.trains))
    check_device(device)
    checkpoint = Path(checkpoint)
    record = read_run_record(checkpoint)
    digest = checkpoint_digest(checkpoint)  # of what is loaded next
    out = _check_out_dir(out)
    agent = Agent.from_checkpoint(checkpoint, device=device)
    seed, trained, train_task = record["seed"], record["step"], record["task"]
    seeds = spec.eval_seeds(seed)
    t0 = time.perf_counter()
    evaluations = []
    for task in spec.eval_tasks:
        env = env_factory(task, agent)()
        evaluations.append(results.evaluation(trained, task, evaluate(agent, env, seeds)))
        env.close()
    data = results.build(spec.id, train_task, _agent_record(agent, trained), seed, seeds,
                         evaluations, time.perf_counter() - t0, checkpoint=digest)
    name = run_dir_name(agent, train_task, record["protocol"], seed, spec.id)
    return _write_results(out / f"{name}.json", data)


def _tensorboard(run_dir: Path, start: int):
    """A writer for the run's scalars; a resumed run drops what was logged after ``start``."""
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(run_dir / "tb"), purge_step=start + 1 if start else None)
