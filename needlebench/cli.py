"""The ``needlebench`` console script. Thin: it parses arguments and calls library functions.

Bad arguments end with one clear line on stderr and a non-zero exit, before any work starts.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from .tasks.registry import DEFAULT_TASK


def _fail(message: str) -> int:
    print(f"needlebench: {message}", file=sys.stderr)
    return 2


class _Parser(argparse.ArgumentParser):
    """Bad arguments: one line on stderr (``needlebench run: error: ...``), exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _count(minimum: int):
    """An argparse type: an integer of at least ``minimum``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        if value >= 2**31:
            raise argparse.ArgumentTypeError(f"must be below 2**31, got {value}")
        return value
    return parse


def _path(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("empty path")
    return text


def _list(args: argparse.Namespace) -> int:
    from .agents import AGENTS, resolve
    from .agents.registry import check_agent, plugins
    from .protocols.specs import PROTOCOLS
    from .tasks.registry import TASKS

    if args.agent is not None:  # one agent's settable hyperparameters on its (default) preset
        run, spec = resolve(args.agent, args.preset), check_agent(args.agent)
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
    from .agents.registry import parse_set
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
    from .agents.registry import parse_set
    from .agents.run_config import RUN_RECORD
    from .protocols import external
    from .protocols.results import load
    from .protocols.runner import evaluate_checkpoint

    if (args.checkpoint is None) == (args.checkpoints is None):
        return _fail("eval: give one of --checkpoint DIR and --checkpoints 'DIR/step-{step}'")
    common = {"device": args.device, "threads": args.threads}
    built = {"preset": args.preset, "overrides": parse_set(args.set), "seed": args.seed or 0,
             "task": args.task or DEFAULT_TASK, **common}
    try:
        if args.checkpoints is not None:
            if args.agent is None:
                return _fail("eval --checkpoints needs --agent NAME (the class that loads them)")
            path = external.evaluate_marks(args.agent, args.checkpoints, args.protocol, args.out,
                                           **built)
        elif args.agent is not None and not (Path(args.checkpoint) / RUN_RECORD).is_file():
            path = external.evaluate_weights(args.agent, args.checkpoint, args.protocol, args.out,
                                             trained_steps=args.trained_steps, **built)
        else:
            _record_only(args)
            path = evaluate_checkpoint(args.checkpoint, args.protocol, args.out,
                                       trust_code=args.trust_code or args.agent is not None,
                                       workers=args.workers, **common)
    except KeyboardInterrupt:
        print("\nneedlebench: interrupted: no results file written", file=sys.stderr)
        return 130
    data = load(path)
    for e in data["evaluations"]:
        print(f"  {e['task']:34s} success {e['success_rate']:.2f} ({e['n_episodes']} episodes)")
    print(path)
    return 0


def _record_only(args: argparse.Namespace) -> None:
    """Refuse options that a checkpoint with a run record takes from the record, and an
    ``--agent`` other than the record's."""
    given = [f"--{k.replace('_', '-')}" for k in ("preset", "seed", "task", "trained_steps")
             if getattr(args, k) not in (None, 0)] + (["--set"] if args.set else [])
    if given:
        raise ValueError(f"eval: {', '.join(given)}: {args.checkpoint!r} has a run record, "
                         "which says how its agent was built")
    if args.agent is not None:
        from .agents.run_config import read_run_record

        record = read_run_record(args.checkpoint)
        if args.agent not in (record["agent"], record.get("entry")):
            raise ValueError(f"eval: {args.checkpoint!r} holds agent "
                             f"{record.get('entry') or record['agent']!r}, not {args.agent!r}")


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


def _torch_arguments(parser: argparse.ArgumentParser) -> None:
    """``--device``, ``--threads`` and ``--act-timeout``, for the commands that run an agent."""
    from .protocols.watchdog import timeout_argument

    timeout_argument(parser)
    parser.add_argument("--device", default=None, help="torch device (default: cuda if present)")
    parser.add_argument("--threads", type=_count(1), default=None,
                        help="torch CPU threads (default: torch's own, one per core)")


def build_parser() -> argparse.ArgumentParser:
    from .agents import AGENTS
    from .protocols.specs import PROTOCOLS

    agents = ", ".join(sorted(AGENTS))
    agent_help = (f"a built-in agent ({agents}), an installed plugin's name (entry point group "
                  "needlebench.agents) or package.module:ClassName; importing a plugin runs it")
    parser = _Parser(prog="needlebench", description="needle-picking benchmark")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    ls = sub.add_parser("list", help="list tasks, agents and protocols, or one agent's "
                        "settable hyperparameters (--agent)")
    ls.add_argument("--agent", default=None, help=agent_help)
    ls.add_argument("--preset", default=None)
    ls.set_defaults(func=_list)

    r = sub.add_parser("run", help="train an agent under a protocol and write a results file")
    r.add_argument("--agent", default="dreamerfd", help=agent_help)
    r.add_argument("--task", default=DEFAULT_TASK)
    r.add_argument("--protocol", default="quick-train",
                   choices=[p.id for p in PROTOCOLS.values() if p.trains])
    r.add_argument("--seed", type=_count(0), default=0)
    r.add_argument("--out", type=_path, default="runs")
    r.add_argument("--preset", default=None,
                   help="agent preset (default: the protocol's, else paper with CUDA, cpu "
                        "without; PPO: default)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change one hyperparameter of the preset (repeatable), e.g. --set "
                        "batch=16; unknown keys are refused with the valid ones")
    r.add_argument("--checkpoint-every", type=_count(1), default=None, metavar="STEPS",
                   help="also checkpoint every STEPS env steps between evaluation marks, so an "
                        "interrupted run resumes from there (default: at marks only)")
    r.add_argument("--eval-workers", type=_count(1), default=1, metavar="N",
                   help="processes for the evaluations at marks, one torch thread each "
                        "(default 1: in the training process)")
    r.add_argument("--until", type=_count(1), default=None, metavar="STEP",
                   help="stop at this evaluation mark, before the protocol's end: the results "
                        "file (<run>-at<STEP>.json) says it stopped there; the same command "
                        "with a later --until (or none) carries on from it")
    r.add_argument("--from", dest="continue_from", type=_path, default=None, metavar="RUN_DIR",
                   help="carry on a run folder of a shorter protocol that begins as this one "
                        "(paper-early into paper-train), of the same agent, config, task and "
                        "seed, instead of starting from step 0")
    _torch_arguments(r)
    r.set_defaults(func=_run)

    evaluations = [p.id for p in PROTOCOLS.values() if not p.trains]
    e = sub.add_parser("eval", help=f"evaluate a checkpoint ({', '.join(evaluations)}), or a "
                       "training protocol's marks saved by your own loop (--checkpoints)")
    e.add_argument("--checkpoint", default=None,
                   help="a checkpoint: needlebench's (with run.json), or any directory the "
                        "--agent's load reads")
    e.add_argument("--checkpoints", default=None, metavar="'DIR/step-{step}'",
                   help="a training protocol's marks, evaluated afterwards: the --agent loaded "
                        "from the directory saved at each mark")
    e.add_argument("--protocol", default="paper-transfer", choices=list(PROTOCOLS),
                   help=f"with --checkpoint an evaluation protocol ({', '.join(evaluations)}; "
                        "smoke-eval: 3 episodes, seconds); with --checkpoints a training "
                        "protocol, whose marks they are")
    e.add_argument("--agent", default=None,
                   help=f"{agent_help}; for a checkpoint without run.json, or to name the "
                        "outside agent a run record holds")
    e.add_argument("--preset", default=None, help="the --agent's preset (no run.json)")
    e.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a hyperparameter of the --agent (no run.json), as for run")
    e.add_argument("--seed", type=_count(0), default=None,
                   help="its training seed (no run.json; picks the episodes; default 0)")
    e.add_argument("--task", default=None, help="the task it trained on (no run.json; default "
                   "NeedlePick-Standard-v1)")
    e.add_argument("--trained-steps", type=_count(0), default=0,
                   help="environment steps it trained for (no run.json; recorded)")
    e.add_argument("--trust-code", action="store_true",
                   help="rebuild the outside agent a run record names: this imports and runs "
                        "its code")
    e.add_argument("--out", type=_path, default="runs")
    e.add_argument("--workers", type=_count(1), default=None, metavar="N",
                   help="processes playing the episodes, --threads torch threads each (default: "
                        "the cores, capped by the episodes; 1: this process); the same file")
    _torch_arguments(e)
    e.set_defaults(func=_eval)

    d = sub.add_parser("demos", help="record scripted demonstrations (lossless .npz episodes)")
    d.add_argument("--task", default=DEFAULT_TASK)
    d.add_argument("--steps", type=_count(1), default=8000)
    d.add_argument("--obs-mode", default="dsa", choices=["dsa", "mixed"])
    d.add_argument("--h-clutch", type=_count(0), default=6)
    d.add_argument("--seed", type=_count(0), default=10_000)
    d.add_argument("--out", type=_path, default="demos")
    d.add_argument("--minari", default=None, metavar="DATASET_ID",
                   help="also write a Minari dataset, e.g. needlebench/standard-dsa-v0")
    d.set_defaults(func=_demos)

    v = sub.add_parser("validate", help="check results files (schema and consistency)")
    v.add_argument("files", nargs="+")
    v.set_defaults(func=_validate)

    g = sub.add_parser("render", help="render an episode to GIF or PNG: the scripted "
                       "demonstrator's, or a trained agent's with --checkpoint")
    g.add_argument("--checkpoint", default=None,
                   help="a trained agent's checkpoint: its greedy evaluation episode, the camera "
                        "beside its image input, the action on every frame")
    g.add_argument("--task", default=None,
                   help="default: NeedlePick-Standard-v1, or the checkpoint's training task")
    g.add_argument("--out", default="episode.gif", help="a .gif (animation) or .png (key frames)")
    g.add_argument("--seed", type=_count(0), default=None,
                   help="default: 0, or the checkpoint's first evaluation episode")
    g.add_argument("--size", type=_count(16), default=320, help="frame size in pixels")
    g.add_argument("--trust-code", action="store_true",
                   help="render an outside agent's checkpoint: this imports and runs its code")
    g.add_argument("--obs-mode", choices=["rgb", "dsa"], default="rgb",
                   help="rgb: the camera; dsa: RGB, depth and the three DSA channels side by side")
    g.set_defaults(func=_render)

    from .leaderboard.cli import add_subcommands
    from .sweep.cli import add_subcommands as add_sweep

    add_subcommands(sub)
    add_sweep(sub)
    return parser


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
