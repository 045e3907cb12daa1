"""Run a protocol: train an agent with evaluation marks, or evaluate a checkpoint; write results.

Evaluation belongs to the runner alone: a separate environment, its own seeds (the same
episodes at every mark), only ``agent.act``, and every episode counted. At every mark the
agent's checkpoint, its run record (``run.json``) and the progress so far are saved as one
unit (and, with ``checkpoint_every``, between marks too, without an evaluation), so rerunning
the same command after an interruption at any point resumes from the last checkpoint. A run
holds an exclusive lock on its directory: a second run into the same directory is refused. A
results file records the digest of the checkpoint it evaluated (:mod:`.digest`; a training
run's is its final checkpoint's).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import gymnasium as gym

from ..agents.base import Agent, same_config
from ..agents.registry import build, resolve, restore
from ..agents.run_config import RunConfig, read_run_record, write_run_record
from ..rollout import rollout
from ..tasks.wrappers import make_env
from . import results
from .digest import checkpoint_digest
from .environment import environment
from .parallel import Pool, by_task, check_workers, play
from .progress import Progress
from .run_dir import PROGRESS, check_out_dir, locked, save_checkpoint, tensorboard
from .specs import PROTOCOLS, Protocol, get_protocol

log = logging.getLogger(__name__)


def env_factory(task: str, agent: Agent, **kwargs: Any) -> Callable[[], gym.Env]:
    """Environments with the agent's observations and Virtual Clutch (``kwargs``: more
    arguments of the env, e.g. ``render_mode``)."""
    return lambda: make_env(task, agent.obs_mode, agent.h_clutch, **kwargs)


def evaluate(agent: Agent, env: gym.Env, seeds: list[int]) -> list[dict]:
    """One episode per seed, actions from ``agent.act``; returns the per-episode records."""
    agent.bind(env)
    episodes = []
    for seed in seeds:
        agent.reset()
        episodes.append(rollout(env, agent.act, seed)[0])
    return episodes


def _agent_record(run: RunConfig, agent: Agent, trained_steps: int | None = None) -> dict:
    record = {"name": run.agent, "preset": run.preset, "config_hash": run.config_hash,
              "config": run.config_dict(), "overrides": dict(run.overrides),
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


def run_name(agent: str, task: str, protocol: str, seed: int, config_hash: str | None = None,
             evaluation: str | None = None) -> str:
    """A run's directory and results-file stem: ``<agent>-<task>-<protocol>-s<seed>``, then
    ``-<config hash>`` for a run with overrides, then ``-<evaluation protocol>`` for an
    evaluation of its checkpoint."""
    parts = [f"{agent}-{task}-{protocol}-s{seed}", config_hash, evaluation]
    return "-".join(p for p in parts if p)


def run_dir_name(run: RunConfig, evaluation: str | None = None) -> str:
    """:func:`run_name` of ``run`` (its config hash when it has overrides)."""
    return run_name(run.agent, run.task, run.protocol, run.seed,
                    run.config_hash if run.overrides else None, evaluation)


def train(agent_name: str, task: str, protocol: str | Protocol, seed: int, out: str | os.PathLike,
          preset: str | None = None, device: str | None = None,
          progress: bool | None = None, overrides: Mapping[str, Any] | None = None,
          threads: int | None = None, checkpoint_every: int | None = None,
          eval_workers: int = 1) -> Path:
    """Train ``agent_name`` on ``task`` under a training protocol; returns the results file.

    ``preset`` defaults to the protocol's (``smoke``) where the agent has it, else the agent's
    own default. ``overrides`` change hyperparameters of the preset (``--set key=value``).
    ``progress``: None shows a bar on a terminal and phase lines always; False is silent.
    ``threads``: torch CPU threads (default: torch's own). ``checkpoint_every``: also save a
    checkpoint to resume from every this many steps between marks (default: at marks only).
    ``eval_workers``: processes for the marks' evaluations (:mod:`.parallel`; default 1, in
    this process, while training has the core). None of these is part of the run's identity.
    """
    spec = protocol if isinstance(protocol, Protocol) else get_protocol(protocol)
    if not spec.trains:
        raise ValueError(f"protocol {spec.id!r} evaluates a checkpoint: use `needlebench eval`")
    if task not in gym.registry:
        raise ValueError(f"unknown task {task!r} (see `needlebench list`)")
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**31:
        raise ValueError(f"seed must be an integer in [0, 2**31), got {seed!r}")
    check_device(device)
    if checkpoint_every is not None and (not isinstance(checkpoint_every, int)
                                         or isinstance(checkpoint_every, bool)
                                         or checkpoint_every < 1):
        raise ValueError(f"checkpoint_every must be a positive integer, got {checkpoint_every!r}")
    run = resolve(agent_name, preset, overrides, protocol_preset=spec.preset, seed=seed,
                  task=task, protocol=spec.id, device=device, threads=threads)
    eval_workers = check_workers(eval_workers, spec.eval_episodes)
    out = check_out_dir(out)
    _set_threads(run.threads)
    agent = build(run)
    run_dir = out / run_dir_name(run)
    run_dir.mkdir(exist_ok=True)
    with locked(run_dir):
        return _train(run, agent, spec, out, run_dir, progress, checkpoint_every, eval_workers)


def _set_threads(threads: int | None) -> None:
    if threads is not None:
        import torch

        torch.set_num_threads(threads)


def _train(run: RunConfig, agent: Agent, spec: Protocol, out: Path, run_dir: Path,
           progress: bool | None, checkpoint_every: int | None, eval_workers: int) -> Path:
    task, seed = run.task, run.seed
    state_file = run_dir / PROGRESS  # a copy for watchers (a sweep); the checkpoint's is the truth
    final, old = run_dir / "checkpoint", run_dir / ".checkpoint.old"
    if old.exists() and not final.exists():  # killed between the two renames of a save
        os.replace(old, final)
    evaluations, start, elapsed = [], 0, 0.0
    saved = _saved(run_dir)
    if saved:  # resume from the last checkpoint
        start, elapsed = saved["step"], saved["wall_time_s"]
        record = read_run_record(final) if start > 0 else None
        # A checkpoint saved before a field was added or removed (at its neutral value) resumes.
        if saved["agent"] != run.config_hash and not (record and same_config(
                agent.config(), record["config"], agent.compatible_fields())):
            raise ValueError(f"{str(run_dir)!r} holds a run with another config; use a new --out")
        evaluations = [e for e in saved["evaluations"] if e["step"] <= start]
        if record:
            if record["step"] != start:
                raise ValueError(f"{str(run_dir)!r}: its checkpoint is not of step {start}, "
                                 "the progress file's; use a new --out")
            agent.load(final)
    run_env = saved.get("environment") if start else None
    run_env = _resumed(run_env, start) if run_env else environment()  # the code that trains
    make_env = env_factory(task, agent)
    eval_env = make_env()
    seeds = spec.eval_seeds(seed)
    marks = set(spec.eval_steps())
    writer = tensorboard(run_dir, start)
    bar = Progress(spec.train_steps, start, sys.stderr.isatty() if progress is None else progress,
                   progress is not False)
    log.info("%s (%s) on %s, %s, seed %d: steps %d to %d -> %s", run.agent, run.preset, task,
             spec.id, seed, start, spec.train_steps, run_dir)
    t0 = time.perf_counter() - elapsed

    def write(step: int, scalars: Mapping[str, float] | None) -> None:
        for key, value in (scalars or {}).items():
            writer.add_scalar(key, value, step)

    def callback(step: int, scalars: Mapping[str, float] | None = None) -> bool:
        bar.step(evaluations[-1]["success_rate"] if evaluations else None)
        write(step, scalars)
        if step in marks:
            ev = results.evaluation(step, task, _evaluate_mark(agent, run, step, eval_env, seeds,
                                                               pool, run_dir))
            evaluations.append(ev)
            log.info("step %d: evaluation success %.2f over %d episodes", step,
                     ev["success_rate"], ev["n_episodes"])
            write(step, {"eval/success_rate": ev["success_rate"],
                         "eval/mean_return": ev["mean_return"]})
        elif not checkpoint_every or step % checkpoint_every:
            return False
        writer.flush()
        state = {"step": step, "evaluations": evaluations, "wall_time_s": time.perf_counter() - t0,
                 "agent": run.config_hash, "environment": run_env}
        save_checkpoint(run_dir, agent, run, state, step=step,
                        commit=run_env.get("git", {}).get("commit"))
        results.write_json(state_file, state)
        return step in marks

    stack = contextlib.ExitStack()  # the evaluation workers, if any, end with the run
    pool = stack.enter_context(Pool(eval_workers, run.device)) if eval_workers > 1 else None
    try:
        with stack:
            agent.train(make_env, spec.train_steps, callback, run_dir, start_step=start,
                        demo_steps=spec.demo_steps)
    except KeyboardInterrupt:
        bar.close()
        done = _saved(run_dir).get("step", 0)
        raise SystemExit(f"\ninterrupted: checkpoint at step {done} in {run_dir}; rerun the "
                         "same command to resume") from None
    finally:
        eval_env.close()
        writer.close()
        bar.close()
    data = results.build(spec.id, task, _agent_record(run, agent), seed, seeds, evaluations,
                         time.perf_counter() - t0, run_env,
                         checkpoint_digest(final) if final.is_dir() else None)
    return _write_results(out / f"{run_dir.name}.json", data)


def _evaluate_mark(agent: Agent, run: RunConfig, step: int, env: gym.Env, seeds: list[int],
                   pool: Pool | None, run_dir: Path) -> list[dict]:
    """A mark's episodes: the agent's own, or the pool's, built from its state saved now."""
    if pool is None:
        return evaluate(agent, env, seeds)
    saved = run_dir / ".eval-agent"
    shutil.rmtree(saved, ignore_errors=True)
    agent.save(saved)
    write_run_record(saved, run, step=step)
    pool.load(saved)
    shutil.rmtree(saved)
    return pool.play([(run.task, s) for s in seeds])


def _saved(run_dir: Path) -> dict:
    """The progress saved with the run's checkpoint ({} before the first one); a checkpoint
    from before progress moved into it has its progress beside it."""
    for path in (run_dir / "checkpoint" / PROGRESS, run_dir / PROGRESS):
        if path.is_file():
            return json.loads(path.read_text())
    return {}


def _resumed(run_env: dict, start: int) -> dict:
    """The run's environment from its start, with this resume's code added where it differs."""
    now, git = environment()["git"], run_env["git"]
    if (now["commit"], now["dirty"]) != (git.get("commit"), git.get("dirty")):
        git.setdefault("resumed", []).append({"step": start, **now})
    return run_env


def _write_results(path: Path, data: dict) -> Path:
    """Write a results file the runner built, after checking it (a failure is a bug here)."""
    found = results.problems(data)
    if found:
        raise RuntimeError(f"the run produced an invalid results file {path.name}: "
                           + "; ".join(found))
    return results.write_json(path, data)


def evaluate_checkpoint(checkpoint: str | os.PathLike, protocol: str, out: str | os.PathLike,
                        device: str | None = None, threads: int | None = None,
                        workers: int | None = 1) -> Path:
    """Evaluate a trained checkpoint under an evaluation protocol (transfer, robustness).

    The agent, its config, training task, protocol and seed come from the checkpoint's
    ``run.json``; the training seed picks the evaluation episodes (the protocol's seeds for
    it, as for every results file). The file is ``<training run>-<protocol>.json``.
    ``workers``: processes playing the episodes (:mod:`.parallel`; None: the cores, capped by
    the episodes), ``threads`` torch threads each (default 1; one: here, torch's own).
    """
    spec = get_protocol(protocol)
    if spec.trains:
        raise ValueError(f"protocol {spec.id!r} trains; evaluate with one of "
                         + ", ".join(p.id for p in PROTOCOLS.values() if not p.trains))
    check_device(device)
    workers = check_workers(workers, spec.eval_episodes * len(spec.eval_tasks))
    checkpoint = Path(checkpoint)
    trained = read_run_record(checkpoint)["step"]
    digest = checkpoint_digest(checkpoint)  # of what is loaded next
    out = check_out_dir(out)
    if workers == 1:
        _set_threads(threads)
    run, agent = restore(checkpoint, device=device)
    seed, train_task = run.seed, run.task
    seeds = spec.eval_seeds(seed)
    t0 = time.perf_counter()
    episodes = [(task, s) for task in spec.eval_tasks for s in seeds]
    records = by_task(episodes, play(agent, checkpoint, episodes, workers, device, threads))
    evaluations = [results.evaluation(trained, task, records[task]) for task in spec.eval_tasks]
    data = results.build(spec.id, train_task, _agent_record(run, agent, trained), seed, seeds,
                         evaluations, time.perf_counter() - t0, checkpoint=digest)
    name = run_dir_name(run, spec.id)
    return _write_results(out / f"{name}.json", data)
