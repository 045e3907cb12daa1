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
import logging
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Mapping

import gymnasium as gym

from ..agents.base import Agent
from ..agents.registry import build, resolve, restore, spec_of
from ..agents.run_config import RunConfig, read_run_record
from ..atomic import check_new
from . import results
from .checks import check_device, check_task_and_seed, set_threads
from .continuation import carry_on, recorded
from .digest import checkpoint_digest
from .environment import environment
from .episodes import env_factory, evaluate
from .guard import StepCount, raised
from .names import results_name, run_dir_name
from .parallel import Pool, by_task, check_workers, play
from .progress import Progress
from .run_dir import RunDir, RunOptions, check_out_dir
from .specs import PROTOCOLS, Protocol, get_protocol
from .writer import agent_record, write_results

log = logging.getLogger(__name__)


def train(agent_name: str, task: str, protocol: str | Protocol, seed: int, out: str | os.PathLike,
          preset: str | None = None, overrides: Mapping[str, Any] | None = None,
          progress: bool | None = None, options: RunOptions | None = None) -> Path:
    """Train ``agent_name`` on ``task`` under a training protocol; returns the results file.

    ``preset`` defaults to the protocol's (``smoke``) where the agent has it, else the agent's
    own default. ``overrides`` change hyperparameters of the preset (``--set key=value``).
    ``progress``: None shows a bar on a terminal and phase lines always; False is silent.
    ``options`` (:class:`~.run_dir.RunOptions`): device, threads, checkpoints between marks,
    evaluation workers, a mark to stop at, a shorter run to carry on; none of it is part of
    the run's identity.
    """
    options = options or RunOptions()
    spec = protocol if isinstance(protocol, Protocol) else get_protocol(protocol)
    if not spec.trains:
        raise ValueError(f"protocol {spec.id!r} evaluates a checkpoint: use `needlebench eval`")
    check_task_and_seed(task, seed)
    check_device(options.device)
    if options.until is not None and options.until not in spec.eval_steps():
        raise ValueError(f"--until {options.until} is not a mark of {spec.id!r} (every "
                         f"{spec.eval_every} steps up to {spec.train_steps})")
    run = resolve(agent_name, preset, overrides, protocol_preset=spec.preset, seed=seed,
                  task=task, protocol=spec.id, device=options.device, threads=options.threads)
    workers = check_workers(options.eval_workers, spec.eval_episodes)
    out = check_out_dir(out)
    set_threads(run.threads)
    check_new(out / results_name(run, spec, options.until))  # a finished run is not run again
    agent = build(run)
    folder = RunDir(out / run_dir_name(run))
    with folder.lock():
        origin = (carry_on(options.continue_from, folder, run, agent, spec)
                  if options.continue_from else recorded(folder))
        return _train(run, agent, spec, out, folder, progress, options, workers, origin)


class _Stopped(BaseException):
    """Raised by the runner's callback at ``--until``, through the agent's loop (which an
    agent catching ``Exception`` cannot swallow)."""


def _train(run: RunConfig, agent: Agent, spec: Protocol, out: Path, folder: RunDir,
           progress: bool | None, options: RunOptions, eval_workers: int,
           origin: dict | None) -> Path:
    """The protocol's loop: train, evaluate at its marks, checkpoint; resumed from the run
    folder's last checkpoint (:meth:`RunDir.resume`); ended at ``options.until``'s mark, the
    agent's loop none the wiser (so the run is exactly the protocol's, up to there)."""
    task, seed, checkpoint_every = run.task, run.seed, options.checkpoint_every
    until = options.until or spec.train_steps
    resumed = folder.resume(agent, run)
    start, evaluations = resumed.step, list(resumed.evaluations)
    if start > until:
        raise ValueError(f"{str(folder.path)!r} is at step {start}, past --until {until}")
    run_env = _resumed(resumed.environment, start) if resumed.environment else environment()
    make_env = env_factory(task, agent)
    eval_env = make_env()
    seeds = spec.eval_seeds(seed)
    marks = set(spec.eval_steps())
    writer = folder.tensorboard(start)
    bar = Progress(spec.train_steps, start, sys.stderr.isatty() if progress is None else progress,
                   progress is not False)
    log.info("%s (%s) on %s, %s, seed %d: steps %d to %d -> %s", run.agent, run.preset, task,
             spec.id, seed, start, spec.train_steps, folder.path)
    t0 = time.perf_counter() - resumed.wall_time_s

    def write(step: int, scalars: Mapping[str, float] | None) -> None:
        for key, value in (scalars or {}).items():
            writer.add_scalar(key, value, step)

    count = StepCount(run.agent, start, spec.train_steps)

    def callback(step: int, scalars: Mapping[str, float] | None = None) -> bool:
        step = count(step)
        bar.step(evaluations[-1]["success_rate"] if evaluations else None)
        write(step, scalars)
        if step in marks:
            ev = results.evaluation(step, task, _evaluate_mark(agent, run, step, eval_env, seeds,
                                                               pool, folder))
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
        folder.save(agent, run, state, step=step, commit=run_env.get("git", {}).get("commit"))
        results.write_json(folder.progress_copy, state)  # for watchers (a sweep)
        if step == until < spec.train_steps:
            raise _Stopped
        return step in marks

    stack = contextlib.ExitStack()  # the evaluation workers, if any, end with the run
    pool = stack.enter_context(Pool(eval_workers, run.device)) if eval_workers > 1 else None
    try:
        with stack:
            if start < until or until == spec.train_steps:
                _call_train(run, agent, make_env, spec, callback, folder.path, start)
        if until == spec.train_steps:
            count.finished()
    except _Stopped:
        pass
    except KeyboardInterrupt:
        bar.close()
        done = folder.saved().get("step", 0)
        raise SystemExit(f"\ninterrupted: checkpoint at step {done} in {folder.path}; rerun "
                         "the same command to resume") from None
    finally:
        eval_env.close()
        writer.close()
        bar.close()
    commit = run_env.get("git", {}).get("commit")
    final = folder.checkpoint
    stopped = until if until < spec.train_steps else None
    data = results.build(spec.id, task, agent_record(run, agent, commit=commit), seed, seeds,
                         evaluations, time.perf_counter() - t0, run_env,
                         checkpoint_digest(final) if final.is_dir() else None,
                         stopped_at=stopped, continued_from=origin)
    return write_results(out / results_name(run, spec, stopped), data)


def _call_train(run: RunConfig, agent: Agent, make_env, spec: Protocol, callback, run_dir: Path,
                start: int) -> None:
    """``agent.train``; an outside agent's failure is one line (ours keep their traceback)."""
    try:
        agent.train(make_env, spec.train_steps, callback, run_dir, start_step=start,
                    demo_steps=spec.demo_steps)
    except (ValueError, KeyboardInterrupt):
        raise
    except Exception as exc:
        if spec_of(run).origin is None:
            raise
        raise raised(run.agent, "train", exc) from None


def _evaluate_mark(agent: Agent, run: RunConfig, step: int, env: gym.Env, seeds: list[int],
                   pool: Pool | None, folder: RunDir) -> list[dict]:
    """A mark's episodes: the agent's own, or the pool's, built from its state saved now."""
    if pool is None:
        return evaluate(agent, env, seeds)
    pool.load(folder.save_scratch(agent, run, step))
    shutil.rmtree(folder.scratch)
    return pool.play([(run.task, s) for s in seeds])


def _resumed(run_env: dict, start: int) -> dict:
    """The run's environment from its start, with this resume's code added where it differs."""
    now, git = environment()["git"], run_env["git"]
    if (now["commit"], now["dirty"]) != (git.get("commit"), git.get("dirty")):
        git.setdefault("resumed", []).append({"step": start, **now})
    return run_env


def evaluate_checkpoint(checkpoint: str | os.PathLike, protocol: str, out: str | os.PathLike,
                        device: str | None = None, threads: int | None = None,
                        trust_code: bool = False, workers: int | None = 1) -> Path:
    """Evaluate a trained checkpoint under an evaluation protocol (transfer, robustness).

    The agent, its config, training task, protocol and seed come from the checkpoint's
    ``run.json``; the training seed picks the evaluation episodes (the protocol's seeds for
    it, as for every results file). The file is ``<training run>-<protocol>.json``. An outside
    agent's record is rebuilt only with ``trust_code`` (it imports and runs its code).
    ``workers``: processes playing the episodes (:mod:`.parallel`; None: the cores, capped by
    the episodes), ``threads`` torch threads each (default 1; one: here, torch's own).
    """
    spec = get_protocol(protocol)
    if spec.trains:
        raise ValueError(f"protocol {spec.id!r} trains; evaluate with one of "
                         + ", ".join(p.id for p in PROTOCOLS.values() if not p.trains))
    check_device(device)
    checkpoint = Path(checkpoint)
    trained = read_run_record(checkpoint)["step"]
    digest = checkpoint_digest(checkpoint)  # of what is loaded next
    out = check_out_dir(out)
    if workers == 1:
        set_threads(threads)
    run, agent = restore(checkpoint, device=device, trust_code=trust_code)
    name = check_new(out / f"{run_dir_name(run, spec.id)}.json")
    seed, train_task = run.seed, run.task
    tasks = spec.tasks_for(train_task)
    workers = check_workers(workers, spec.eval_episodes * len(tasks))
    seeds = spec.eval_seeds(seed)
    t0 = time.perf_counter()
    episodes = [(task, s) for task in tasks for s in seeds]
    records = by_task(episodes, play(agent, checkpoint, episodes, workers, device, threads))
    evaluations = [results.evaluation(trained, task, records[task]) for task in tasks]
    env = environment()
    record = agent_record(run, agent, trained, env["git"]["commit"])
    data = results.build(spec.id, train_task, record, seed, seeds, evaluations,
                         time.perf_counter() - t0, env, checkpoint=digest)
    return write_results(name, data)
