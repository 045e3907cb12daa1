"""Policies trained anywhere, evaluated by the runner's rules into a results file.

- :func:`evaluate_weights`: an agent class (built-in or outside) built with ``--set`` and its
  ``load`` reading a directory that has no ``run.json`` (weights saved by someone's own loop);
- :func:`evaluate_marks`: a training protocol's marks, evaluated afterwards from the weights
  saved at each (``DIR/step-{step}``, e.g. by :mod:`needlebench.protocols.marks`); the file says so
  (``agent.evaluated: "after-training"``);
- :func:`evaluate_policy` (``needlebench.evaluate``): any callable ``policy(obs) -> int`` (with
  an optional ``policy.reset()``), on an evaluation protocol.

Evaluation is the runner's as everywhere: the protocol's tasks and seeds for the training seed,
only ``act``, every episode recorded.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Callable, Mapping

from ..agents import outside
from ..agents.base import SUPERVISION, Agent
from ..agents.registry import resolve, spec_of
from ..agents.run_config import RunConfig
from ..atomic import check_new
from ..tasks.registry import DEFAULT_TASK
from ..untrusted import NAME
from . import results
from .checks import check_task_and_seed, set_threads
from .digest import checkpoint_digest
from .environment import environment
from .guard import checked_load
from .names import run_name
from .parallel import by_task, play_serial
from .run_dir import check_out_dir
from .specs import get_protocol
from .writer import agent_record, write_results

EXTERNAL = "external"  # the training protocol in the names of files of policies trained elsewhere
AFTER_TRAINING = "after-training"  # the suffix of a file of marks evaluated afterwards


def _evaluations(agent: Agent, step: int, tasks: tuple[str, ...], seeds: list[int]) -> list[dict]:
    """``agent``'s evaluation at ``step`` on each of ``tasks``, in this process."""
    episodes = [(task, seed) for task in tasks for seed in seeds]
    records = by_task(episodes, play_serial(agent, episodes))
    return [results.evaluation(step, task, records[task]) for task in tasks]


def evaluate_weights(agent: str, checkpoint: str | os.PathLike, protocol: str,
                     out: str | os.PathLike = "runs", *, preset: str | None = None,
                     overrides: Mapping[str, Any] | None = None, seed: int = 0,
                     task: str = DEFAULT_TASK, trained_steps: int = 0,
                     device: str | None = None, threads: int | None = None) -> Path:
    """Evaluate ``agent`` (built with ``preset`` and ``overrides``, then ``load(checkpoint)``)
    under evaluation ``protocol``; ``seed`` is its training seed (it picks the episodes),
    ``task`` the task it trained on, ``trained_steps`` what it trained for."""
    spec = get_protocol(protocol)
    if spec.trains:
        raise ValueError(f"protocol {spec.id!r} trains: evaluate its marks with --checkpoints")
    check_task_and_seed(task, seed)
    run = resolve(agent, preset, overrides, seed=seed, task=task, protocol=EXTERNAL,
                  device=device, threads=threads)
    directory = Path(checkpoint)
    out = check_out_dir(out)
    name = run_name(run.agent, task, EXTERNAL, seed, run.config_hash if run.overrides else None,
                    spec.id)
    path = check_new(out / f"{name}.json")
    set_threads(threads)
    loaded = checked_load(spec_of(run).build(run), directory)
    digest = checkpoint_digest(directory)
    seeds, t0, env = spec.eval_seeds(seed), time.perf_counter(), environment()
    evaluations = _evaluations(loaded, trained_steps, spec.tasks_for(task), seeds)
    data = results.build(spec.id, task, agent_record(run, loaded, trained_steps,
                                                      env["git"]["commit"]),
                         seed, seeds, evaluations, time.perf_counter() - t0, env, digest)
    return write_results(path, data)


def evaluate_marks(agent: str, template: str, protocol: str, out: str | os.PathLike = "runs", *,
                   preset: str | None = None, overrides: Mapping[str, Any] | None = None,
                   seed: int = 0, task: str = DEFAULT_TASK, device: str | None = None,
                   threads: int | None = None) -> Path:
    """Evaluate training ``protocol``'s marks afterwards: at each mark ``step``, ``agent``
    loaded from ``template.format(step=step)``, on ``task`` with the protocol's seeds. The
    file records its last mark's checkpoint digest and ``agent.evaluated: after-training``."""
    spec = get_protocol(protocol)
    if not spec.trains:
        raise ValueError(f"protocol {spec.id!r} evaluates one checkpoint: use --checkpoint")
    if "{step}" not in template:
        raise ValueError(f"--checkpoints {template!r} must contain {{step}}, e.g. 'DIR/step-{{step}}'")
    check_task_and_seed(task, seed)
    run = resolve(agent, preset, overrides, protocol_preset=spec.preset, seed=seed, task=task,
                  protocol=spec.id, device=device, threads=threads)
    dirs = {step: Path(template.replace("{step}", str(step))) for step in spec.eval_steps()}
    missing = [str(d) for d in dirs.values() if not d.is_dir()]
    if missing:
        raise ValueError(f"no checkpoint for {len(missing)} of the {len(dirs)} marks of "
                         f"{spec.id!r}, first {missing[0]!r}")
    out = check_out_dir(out)
    name = run_name(run.agent, task, spec.id, seed, run.config_hash if run.overrides else None,
                    AFTER_TRAINING)  # never the name of the run that saved the marks
    path = check_new(out / f"{name}.json")
    set_threads(threads)
    seeds, t0, env, evaluations = spec.eval_seeds(seed), time.perf_counter(), environment(), []
    for step, directory in dirs.items():
        loaded = checked_load(spec_of(run).build(run), directory)
        evaluations += _evaluations(loaded, step, (task,), seeds)
    record = {**agent_record(run, loaded, commit=env["git"]["commit"]),
              "evaluated": AFTER_TRAINING}
    data = results.build(spec.id, task, record, seed, seeds, evaluations,
                         time.perf_counter() - t0, env, checkpoint_digest(dirs[max(dirs)]))
    return write_results(path, data)


class PolicyAgent(Agent):
    """A callable ``policy(obs) -> int`` (and its optional ``reset()``) as an agent."""

    preset = "default"
    outside_code = True  # its act is the caller's code (protocols.watchdog limits it)

    def __init__(self, policy: Callable[[Any], int], name: str, obs_mode: str, h_clutch: int,
                 supervision: str) -> None:
        super().__init__(0)
        self.policy, self.name, self.obs_mode, self.h_clutch = policy, name, obs_mode, h_clutch
        self._supervision = supervision

    @property
    def supervision(self) -> str:
        return self._supervision

    def reset(self) -> None:
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()

    def act(self, obs: Any) -> int:
        return self.policy(obs)


def _policy_origin(policy: Callable) -> dict:
    """``agent.origin`` of a callable: its function's or class's entry, distribution, source."""
    owner = policy if isinstance(policy, type) or hasattr(policy, "__qualname__") else type(policy)
    module = getattr(owner, "__module__", None) or "__main__"
    entry = f"{module}:{getattr(owner, '__qualname__', type(policy).__name__)}"
    return outside.origin(owner, entry)


def evaluate_policy(policy: Callable[[Any], int], protocol: str, *,
                    task: str = DEFAULT_TASK, obs_mode: str, h_clutch: int = 0,
                    name: str, supervision: str, seed: int = 0,
                    out: str | os.PathLike = "runs") -> Path:
    """Evaluate ``policy`` (``policy(obs) -> int``, observations of ``obs_mode`` with Virtual
    Clutch ``h_clutch``) under evaluation ``protocol``, as trained on ``task`` with training
    seed ``seed``; ``name`` labels its row, ``supervision`` (a key of ``SUPERVISION``) says
    what it learned from. Returns the results file's path (it has no checkpoint to verify)."""
    from ..tasks.arguments import OBS_MODES

    if not callable(policy):
        raise ValueError(f"policy must be callable (obs -> action), got {type(policy).__name__}")
    spec = get_protocol(protocol)
    if spec.trains:
        raise ValueError(f"protocol {spec.id!r} trains; evaluate a callable under one of the "
                         "evaluation protocols")
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise ValueError(f"name {name!r} must be letters, digits, '.', '_' or '-' (at most 64)")
    if supervision not in SUPERVISION:
        raise ValueError(f"unknown supervision {supervision!r}; one of {', '.join(SUPERVISION)}")
    if obs_mode not in OBS_MODES:
        raise ValueError(f"unknown obs_mode {obs_mode!r}; one of {', '.join(OBS_MODES)}")
    if not isinstance(h_clutch, int) or isinstance(h_clutch, bool) or h_clutch < 0:
        raise ValueError(f"h_clutch must be a non-negative integer, got {h_clutch!r}")
    check_task_and_seed(task, seed)
    out = check_out_dir(out)
    path = check_new(out / f"{run_name(name, task, EXTERNAL, seed, None, spec.id)}.json")
    agent = PolicyAgent(policy, name, obs_mode, h_clutch, supervision)
    seeds, t0, env = spec.eval_seeds(seed), time.perf_counter(), environment()
    evaluations = _evaluations(agent, 0, spec.tasks_for(task), seeds)
    record = {"name": name, "preset": "default", "config_hash": RunConfig(name).config_hash,
              "config": {}, "overrides": {}, "supervision": supervision, "trained_steps": 0,
              "origin": _policy_origin(policy)}
    data = results.build(spec.id, task, record, seed, seeds, evaluations,
                         time.perf_counter() - t0, env)
    return write_results(path, data)
