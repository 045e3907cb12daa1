"""The ``needlebench`` console script. Thin: it parses arguments and calls library functions.

Bad arguments end with one clear line on stderr and a non-zero exit, before any work starts.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _fail(message: str) -> int:
    print(f"needlebench: {message}", file=sys.stderr)
    return 2


def _list(args: argparse.Namespace) -> int:
    from .agents._registry import DREAMER_VARIANTS
    from .agents.base import AGENTS
    from .protocols.specs import PROTOCOLS
    from .tasks.registry import TASKS

    print("tasks:")
    for task_id, kwargs in TASKS.items():
        print(f"  {task_id:34s} {', '.join(f'{k}={v}' for k, v in kwargs.items())}")
    print("agents:")
    for name in sorted(AGENTS):
        kind = "DreamerV2 family" if name in DREAMER_VARIANTS else "baseline"
        print(f"  {name:34s} {kind}")
    print("protocols:")
    for spec in PROTOCOLS.values():
        print(f"  {spec.id:34s} {spec.description}")
    return 0


def _run(args: argparse.Namespace) -> int:
    from .protocols.runner import train

    path = train(args.agent, args.task, args.protocol, args.seed, args.out, preset=args.preset,
                 device=args.device)
    return _report(path)


def _report(path: Path) -> int:
    from .protocols.results import load

    data = load(path)
    curve = ", ".join(f"{e['step']}: {e['success_rate']:.2f}" for e in data["evaluations"])
    print(f"{path}\n  success by step ({data['evaluations'][0]['task']}): {curve}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from .protocols.runner import evaluate_checkpoint
    from .protocols.results import load

    path = evaluate_checkpoint(args.checkpoint, args.protocol, args.out, device=args.device,
                               seed=args.seed)
    data = load(path)
    for e in data["evaluations"]:
        print(f"  {e['task']:34s} success {e['success_rate']:.2f} ({e['n_episodes']} episodes)")
    print(path)
    return 0


def _demos(args: argparse.Namespace) -> int:
    import gymnasium as gym

    from .demos import collect_demos, export_minari
    from .tasks.wrappers import VirtualClutch

    def make():
        env = gym.make(args.task, obs_mode=args.obs_mode)
        return VirtualClutch(env, args.h_clutch) if args.h_clutch else env

    replay = collect_demos(make, args.steps, Path(args.out), args.obs_mode, seed=args.seed)
    print(f"{len(replay)} demonstration steps in {replay.n_episodes} episodes -> {args.out}")
    if args.minari:
        path = export_minari(replay, args.minari, Path(args.out) / "minari", args.task)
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
    from .render import render_episode

    out = Path(args.out)
    if out.suffix.lower() not in (".gif", ".png"):
        return _fail(f"render: --out must end in .gif or .png, got {args.out!r}")
    if not out.parent.exists():
        return _fail(f"render: directory {str(out.parent)!r} does not exist")
    print(render_episode(args.task, out, seed=args.seed, size=args.size, obs_mode=args.obs_mode))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="needlebench", description="needle-picking benchmark")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list tasks, agents and protocols").set_defaults(func=_list)

    r = sub.add_parser("run", help="train an agent under a protocol and write a results file")
    r.add_argument("--agent", default="dreamerfd")
    r.add_argument("--task", default="NeedlePick-Standard-v0")
    r.add_argument("--protocol", default="quick-train")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", default="runs")
    r.add_argument("--preset", default=None, help="agent preset (default: by device)")
    r.add_argument("--device", default=None, help="torch device (default: cuda if present)")
    r.set_defaults(func=_run)

    e = sub.add_parser("eval", help="evaluate a checkpoint (paper-transfer, paper-robustness)")
    e.add_argument("--checkpoint", required=True)
    e.add_argument("--protocol", default="paper-transfer")
    e.add_argument("--out", default="runs")
    e.add_argument("--seed", type=int, default=None, help="default: the training seed")
    e.add_argument("--device", default=None)
    e.set_defaults(func=_eval)

    d = sub.add_parser("demos", help="record scripted demonstrations (lossless .npz episodes)")
    d.add_argument("--task", default="NeedlePick-Standard-v0")
    d.add_argument("--steps", type=int, default=8000)
    d.add_argument("--obs-mode", default="dsa", choices=["dsa", "mixed"])
    d.add_argument("--h-clutch", type=int, default=6)
    d.add_argument("--seed", type=int, default=10_000)
    d.add_argument("--out", default="demos")
    d.add_argument("--minari", default=None, metavar="DATASET_ID",
                   help="also write a Minari dataset, e.g. needlebench/standard-dsa-v0")
    d.set_defaults(func=_demos)

    v = sub.add_parser("validate", help="check results files (schema and consistency)")
    v.add_argument("files", nargs="+")
    v.set_defaults(func=_validate)

    g = sub.add_parser("render", help="render a scripted-demonstrator episode to GIF or PNG")
    g.add_argument("--task", default="NeedlePick-Standard-v0")
    g.add_argument("--out", default="episode.gif", help="a .gif (animation) or .png (key frames)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--size", type=int, default=320, help="frame size in pixels")
    g.add_argument("--obs-mode", choices=["rgb", "dsa"], default="rgb",
                   help="rgb: the camera; dsa: RGB, depth and the three DSA channels side by side")
    g.set_defaults(func=_render)

    from .leaderboard.cli import add_subcommands

    add_subcommands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import gymnasium as gym

    import needlebench  # noqa: F401  (registers the tasks)

    task = getattr(args, "task", None)
    if task is not None and task not in gym.registry:
        return _fail(f"unknown task {task!r} (see `needlebench list`)")
    try:
        return args.func(args)
    except ValueError as exc:  # bad input found by the library: one line, no traceback
        return _fail(str(exc))


if __name__ == "__main__":
    sys.exit(main())
