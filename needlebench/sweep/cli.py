"""``needlebench sweep``: parse the grid (flags over a TOML file), run it, summarise."""

from __future__ import annotations

import argparse
import importlib.util
import sys

CLUSTER = """\
On a Ray cluster (`ray start --head` on one machine, `ray start --address=HEAD:6379` on the
others, then `--address auto`), every node needs needlebench installed and --out must be
the same shared directory on every node: checkpoints stay where the run wrote them, and
results files are also written by the driver. Exit: 0 all finished, 1 some failed, 2 bad
arguments."""


def _sweep(args: argparse.Namespace) -> int:
    if importlib.util.find_spec("ray") is None:
        from .driver import INSTALL

        print(f"needlebench: {INSTALL}", file=sys.stderr)
        return 2
    from .driver import run_sweep, submit_new
    from .grid import Grid, parse_presets, read_grid

    kw = read_grid(args.grid) if args.grid else {}
    for key in ("agents", "tasks", "seeds", "protocol", "evaluate"):
        if getattr(args, key) is not None:
            kw[key] = getattr(args, key)
    if args.preset is not None:
        kw["preset"], kw["presets"] = parse_presets(args.preset)
    if "agents" not in kw:
        raise ValueError("sweep needs --agents (or agents in --grid)")
    result = run_sweep(Grid(**kw), args.out, address=args.address, num_cpus=args.num_cpus,
                       cpus_per_run=args.cpus_per_run, gpus_per_run=args.gpus_per_run,
                       max_retries=args.max_retries, device=args.device,
                       checkpoint_every=args.checkpoint_every)
    if args.submit:
        submit_new(result, args.leaderboard_dir)
        for path in result.submitted:
            print(f"submitted {path}")
        for line in result.rejected:
            print(f"rejected: {line}", file=sys.stderr)
    return result.exit_code


def add_subcommands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``sweep`` to a CLI's subparsers."""
    s = subparsers.add_parser(
        "sweep", help="agent × task × seed grids as Ray tasks (pip install 'needlebench[sweep]')",
        description="Train every agent × task × seed under one protocol as Ray tasks, then "
        "run evaluation protocols on every checkpoint. Finished runs are skipped, interrupted "
        "ones resume from their checkpoints.", epilog=CLUSTER,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("--grid", help="a TOML file: agents, tasks, seeds, protocol, preset, "
                   "[presets], evaluate (flags given here override it)")
    s.add_argument("--agents", help="comma-separated, e.g. dreamerfd,ppo")
    s.add_argument("--tasks", help="comma-separated (default NeedlePick-Standard-v1)")
    s.add_argument("--seeds", help="e.g. 0-4, 0,2,5 or 0-2,7 (default 0)")
    s.add_argument("--protocol", help="a training protocol (default quick-train)")
    s.add_argument("--preset", help="every agent's preset, and/or agent=preset pairs: "
                   "small or dreamerfd=small,ppo=tiny")
    s.add_argument("--evaluate", help="evaluation protocols for every checkpoint, e.g. "
                   "paper-transfer,family-transfer,paper-robustness")
    s.add_argument("--out", default="runs", help="results and run directories (shared storage "
                   "on a cluster)")
    s.add_argument("--address", help="join a Ray cluster: auto or ray://host:port (default: "
                   "start a local Ray)")
    s.add_argument("--num-cpus", type=int, help="local Ray only (default: every core)")
    s.add_argument("--cpus-per-run", type=float, default=1, help="CPUs per run, also its torch "
                   "threads (default 1)")
    s.add_argument("--gpus-per-run", type=float, default=0, help="default 0")
    s.add_argument("--max-retries", type=int, default=2, help="retries of a run whose worker "
                   "died (default 2); a run that raises is not retried")
    s.add_argument("--checkpoint-every", type=int, default=None, metavar="STEPS",
                   help="each run also checkpoints every STEPS env steps between marks, so a "
                        "retried run resumes from there (default: at marks only)")
    s.add_argument("--device", help="torch device (default: cuda with --gpus-per-run, else cpu)")
    s.add_argument("--submit", action="store_true", help="submit every new results file to "
                   "the leaderboard")
    s.add_argument("--leaderboard-dir", default="leaderboard")
    s.set_defaults(func=_sweep)
