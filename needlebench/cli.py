"""The ``needlebench`` console script. Thin: it parses arguments and calls library functions.

Bad arguments end with one clear line on stderr and a non-zero exit, before any work starts.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from . import cli_parser
from .tasks.registry import DEFAULT_TASK


def _fail(message: str) -> int:
    print(f"needlebench: {message}", file=sys.stderr)
    return 2


def _list(args: argparse.Namespace) -> int:
    from .agents import AGENTS, resolve
    from .agents.registry import plugins
    from .protocols.specs import PROTOCOLS
    from .tasks.registry import TASKS

    if args.agent is not None:  # one agent's settable hyperparameters on its (default) preset
        run = resolve(args.agent, args.preset)
        spec = run.spec
        fields = spec.fields(run.preset)
        print(f"{run.agent} ({spec.source}), preset {run.preset}: "
              + ("no hyperparameters" if not fields else f"{len(fields)} settable with --set"))
        for key, value in fields.items():
            print(f"  {key:24s} {value!r}")
        return 0

    print("tasks:")
    for task_id, kwargs in TASKS.items():
        print(f"  {task_id:34s} {', '.join(f'{k}={v}' for k, v in kwargs.items())}")
    print("agents:")
    for name, spec in sorted(AGENTS.items()):
        presets = f"presets: {', '.join(spec.presets)}" if spec.presets else "no presets"
        print(f"  {name:34s} needlebench; {spec.family}; {presets}")
    for name, value, dist in plugins():  # entry points, listed without importing them
        refused = "; refused: shadows a built-in agent" if name in AGENTS else ""
        print(f"  {name:34s} {dist}; plugin {value}{refused}")
    print("protocols:")
    for spec in PROTOCOLS.values():
        print(f"  {spec.id:34s} {spec.description}")
    return 0


def _run(args: argparse.Namespace) -> int:
    if sys.stderr.isatty():  # a transient status while torch loads (seconds); overwritten
        sys.stderr.write("needlebench: loading\r")
        sys.stderr.flush()
    from .agents.overrides import parse_set
    from .protocols.run_dir import RunOptions
    from .protocols.runner import train

    options = RunOptions(args.device, args.threads, args.checkpoint_every, args.eval_workers,
                         args.until, args.continue_from)
    path = train(args.agent, args.task, args.protocol, args.seed, args.out, preset=args.preset,
                 overrides=parse_set(args.set), options=options)
    return _report(path)


def _report(path: Path) -> int:
    from .protocols.results import load

    data = load(path)
    curve = ", ".join(f"{e['step']}: {e['success_rate']:.2f}" for e in data["evaluations"])
    print(f"{path}\n  success by step ({data['evaluations'][0]['task']}): {curve}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from .agents.overrides import parse_set
    from .protocols.evaluation import run_evaluation
    from .protocols.results import load

    path = run_evaluation(args.protocol, args.out, checkpoint=args.checkpoint,
                          checkpoints=args.checkpoints, agent=args.agent, preset=args.preset,
                          overrides=parse_set(args.set), seed=args.seed, task=args.task,
                          trained_steps=args.trained_steps, trust_code=args.trust_code,
                          workers=args.workers, device=args.device, threads=args.threads)
    data = load(path)
    for e in data["evaluations"]:
        print(f"  {e['task']:34s} success {e['success_rate']:.2f} ({e['n_episodes']} episodes)")
    print(path)
    return 0


def _demos(args: argparse.Namespace) -> int:
    from .agents.demos import collect_demos, export_minari
    from .tasks.wrappers import make_env

    if Path(args.out).exists() and not Path(args.out).is_dir():
        return _fail(f"demos: --out {args.out!r} is a file, not a directory")
    if args.minari and importlib.util.find_spec("minari") is None:
        return _fail("demos --minari needs Minari: pip install 'needlebench[minari]'")

    def make():
        return make_env(args.task, args.obs_mode, args.h_clutch)

    replay = collect_demos(make, args.steps, Path(args.out), args.obs_mode, seed=args.seed)
    print(f"{len(replay)} demonstration steps in {replay.n_episodes} episodes -> {args.out}")
    if args.minari:
        path = export_minari(replay, args.minari)
        print(f"Minari dataset {args.minari!r} -> {path}")
    return 0


def _validate(args: argparse.Namespace) -> int:
    from .protocols.results import load, problems

    bad = 0
    for name in args.files:
        try:
            found = problems(load(name))
        except ValueError as exc:
            found = [str(exc)]
        for line in found:
            print(f"{name}: {line}")
        if not found:
            print(f"{name}: ok")
        bad += bool(found)
    return 1 if bad else 0


def _render(args: argparse.Namespace) -> int:
    from .render import render_checkpoint, render_episode

    out = Path(args.out)
    if out.suffix.lower() not in (".gif", ".png"):
        return _fail(f"render: --out must end in .gif or .png, got {args.out!r}")
    if not out.parent.is_dir():
        return _fail(f"render: {str(out.parent)!r} is not a directory")
    if args.size > 2048:
        return _fail(f"render: --size must be at most 2048, got {args.size}")
    if args.checkpoint is not None:
        print(render_checkpoint(args.checkpoint, out, seed=args.seed, size=args.size,
                                task=args.task, trust_code=args.trust_code))
        return 0
    print(render_episode(args.task or DEFAULT_TASK, out, seed=args.seed or 0,
                         size=args.size, obs_mode=args.obs_mode))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The console script's parser (:mod:`.cli_parser`), each subcommand calling its function here."""
    return cli_parser.build_parser({"list": _list, "run": _run, "eval": _eval, "demos": _demos,
                                    "validate": _validate, "render": _render})


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import gymnasium as gym

    import needlebench  # noqa: F401  (registers the tasks)

    task = getattr(args, "task", None)
    if task is not None and task not in gym.registry:
        return _fail(f"unknown task {task!r} (see `needlebench list`)")
    from .protocols.parallel import WorkerError
    from .protocols.watchdog import act_limit, stop_signals

    try:
        with stop_signals(), act_limit(getattr(args, "act_timeout", None)):
            return args.func(args)
    except ValueError as exc:  # bad input found by the library: one line, no traceback
        return _fail(str(exc))
    except KeyboardInterrupt:
        print("\nneedlebench: interrupted: no results file written", file=sys.stderr)
        return 130
    except WorkerError as exc:  # an evaluation worker raised or died: the episode, one line
        print(f"needlebench: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
