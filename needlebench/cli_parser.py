"""The ``needlebench`` console script's arguments: every subcommand, its options and their types."""

from __future__ import annotations

import argparse
from typing import Callable, Mapping

from .tasks.registry import DEFAULT_TASK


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


def _torch_arguments(parser: argparse.ArgumentParser) -> None:
    """``--device``, ``--threads`` and ``--act-timeout``, for the commands that run an agent."""
    from .protocols.watchdog import timeout_argument

    timeout_argument(parser)
    parser.add_argument("--device", default=None, help="torch device (default: cuda if present)")
    parser.add_argument("--threads", type=_count(1), default=None,
                        help="torch CPU threads (default: torch's own, one per core)")


def build_parser(commands: Mapping[str, Callable[[argparse.Namespace], int]]
                 ) -> argparse.ArgumentParser:
    """The parser of every subcommand, each calling its function in ``commands``."""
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
    ls.set_defaults(func=commands["list"])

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
    r.set_defaults(func=commands["run"])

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
    e.set_defaults(func=commands["eval"])

    d = sub.add_parser("demos", help="record scripted demonstrations (lossless .npz episodes)")
    d.add_argument("--task", default=DEFAULT_TASK)
    d.add_argument("--steps", type=_count(1), default=8000)
    d.add_argument("--obs-mode", default="dsa", choices=["dsa", "mixed"])
    d.add_argument("--h-clutch", type=_count(0), default=6)
    d.add_argument("--seed", type=_count(0), default=10_000)
    d.add_argument("--out", type=_path, default="demos")
    d.add_argument("--minari", default=None, metavar="DATASET_ID",
                   help="also write a Minari dataset, e.g. needlebench/standard-dsa-v0")
    d.set_defaults(func=commands["demos"])

    v = sub.add_parser("validate", help="check results files (schema and consistency)")
    v.add_argument("files", nargs="+")
    v.set_defaults(func=commands["validate"])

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
    g.set_defaults(func=commands["render"])

    from .leaderboard.cli import add_subcommands
    from .sweep.cli import add_subcommands as add_sweep

    add_subcommands(sub)
    add_sweep(sub)
    return parser
