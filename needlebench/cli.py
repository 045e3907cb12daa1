"""The ``needlebench`` console script. Thin: it parses arguments and calls library functions."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _list(args: argparse.Namespace) -> int:
    from .tasks.registry import TASKS

    print("tasks:")
    for task_id, kwargs in TASKS.items():
        extra = ", ".join(f"{k}={v}" for k, v in kwargs.items())
        print(f"  {task_id:34s} {extra}")
    return 0


def _render(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import needlebench  # noqa: F401  (registers the tasks)

    from .render import render_episode

    if args.task not in gym.registry:
        raise SystemExit(f"needlebench render: unknown task {args.task!r} (see `needlebench list`)")
    out = Path(args.out)
    if out.suffix.lower() not in (".gif", ".png"):
        raise SystemExit(f"needlebench render: --out must end in .gif or .png, got {args.out!r}")
    if not out.parent.exists():
        raise SystemExit(f"needlebench render: directory {str(out.parent)!r} does not exist")
    summary = render_episode(args.task, out, seed=args.seed, size=args.size, obs_mode=args.obs_mode)
    print(summary)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="needlebench", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list task ids").set_defaults(func=_list)
    r = sub.add_parser("render", help="render a scripted-demonstrator episode to GIF or PNG")
    r.add_argument("--task", default="NeedlePick-Standard-v0")
    r.add_argument("--out", default="episode.gif", help="a .gif (animation) or .png (key frames)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--size", type=int, default=320, help="frame size in pixels")
    r.add_argument("--obs-mode", choices=["rgb", "dsa"], default="rgb",
                   help="rgb: the camera; dsa: RGB, depth and the three DSA channels side by side")
    r.set_defaults(func=_render)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
