"""``needlebench leaderboard submit|build|validate|verify``: one line per problem, non-zero on
failure.

A ``--dir`` that is no writable folder raises :class:`ValueError` (the console script's one
line, exit 2).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..protocols.watchdog import timeout_argument

DEFAULT_DIR = "leaderboard"

# The page and statistics modules (matplotlib, scipy) are imported by the commands that use
# them, so that building the console script's parser stays fast.


def _submit(args: argparse.Namespace) -> int:
    from .submissions import Rejected, submit

    if args.dir is None:  # the default: the checkout's folder, never one made here
        if not Path(DEFAULT_DIR).is_dir():
            raise ValueError(f"no {DEFAULT_DIR}/ folder in {str(Path.cwd())!r}: run from the "
                             "repository root or name the leaderboard folder with --dir")
        args.dir = DEFAULT_DIR
    try:
        print(submit(args.file, args.dir))
    except Rejected as exc:
        for line in exc.problems:
            print(f"{args.file}: rejected: {line}", file=sys.stderr)
        return 1
    return 0


def _build(args: argparse.Namespace) -> int:
    from .pages import Stale, build
    from .submissions import validate

    problems = validate(args.dir)
    for line in problems:
        print(line, file=sys.stderr)
    if problems:
        return 1
    try:
        paths = build(args.dir, check=args.check)
    except Stale as exc:
        for name in exc.files:
            print(f"stale: {name}", file=sys.stderr)
        print("run `needlebench leaderboard build` and commit the result", file=sys.stderr)
        return 1
    print(f"{len(paths)} files {'up to date' if args.check else 'written'} in {args.dir}")
    return 0


def _validate(args: argparse.Namespace) -> int:
    from .submissions import validate

    problems = validate(args.dir)
    for line in problems:
        print(line)
    if not problems:
        print(f"{args.dir}: ok")
    return 1 if problems else 0


def _verify(args: argparse.Namespace) -> int:
    from .verify import Mismatch, verify

    if args.threads is not None:
        if args.threads < 1:
            raise ValueError(f"--threads must be at least 1, got {args.threads}")
        import torch

        torch.set_num_threads(args.threads)
    try:
        done = verify(args.file, args.checkpoint, args.episodes, args.dir, device=args.device,
                      trust_code=args.trust_code, workers=args.workers, threads=args.threads)
    except Mismatch as exc:
        print(f"{args.file}: not verified: {exc}", file=sys.stderr)
        return 1
    for e in done.episodes:
        print(f"  {e['task']:34s} seed {e['seed']}: success {e['success']}, return "
              f"{e['return']}, length {e['length']}: as in the file")
    n = len(done.episodes)
    where = (f"record: {done.record}" if done.record else
             f"not a submission of {args.dir}: no record written")
    print(f"{args.file}: replay-verified {n}/{n}; {where}")
    return 0


def _ship(args: argparse.Namespace) -> int:
    from .shipped import ship

    print(ship(args.file, args.checkpoint, args.dir))
    return 0


def add_subcommands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``leaderboard`` with ``submit``, ``build``, ``validate``, ``verify`` and ``ship`` to a
    CLI's subparsers."""
    lb = subparsers.add_parser("leaderboard", help="submit results, check and build the pages")
    sub = lb.add_subparsers(dest="leaderboard_command", required=True)
    s = sub.add_parser("submit", help="check a results file and add it to the submissions")
    s.add_argument("file")
    s.add_argument("--dir", default=None,
                   help="leaderboard folder, created if missing (default: ./leaderboard, which "
                        "must exist: the repository's)")
    s.set_defaults(func=_submit)
    b = sub.add_parser("build", help="regenerate README.md, index.html and figures/")
    b.add_argument("--check", action="store_true",
                   help="write nothing; fail if the pages are not what the submissions give")
    b.add_argument("--dir", default=DEFAULT_DIR, help="leaderboard folder")
    b.set_defaults(func=_build)
    v = sub.add_parser("validate", help="list every problem of every submission")
    v.add_argument("--dir", default=DEFAULT_DIR, help="leaderboard folder")
    v.set_defaults(func=_validate)
    r = sub.add_parser("verify", help="replay a results file's episodes from its checkpoint and "
                       "record that they match")
    r.add_argument("file", help="a results file (a submission, for a record to be written)")
    r.add_argument("--checkpoint", default=None,
                   help="the checkpoint the file evaluated, or the acting weights shipped for "
                        "it (default: those shipped in <dir>/checkpoints, found by the file's "
                        "recorded digest)")
    r.add_argument("--episodes", type=int, default=10,
                   help="episodes to replay, drawn from the file across its tasks (default 10)")
    r.add_argument("--dir", default=DEFAULT_DIR, help="leaderboard folder")
    r.add_argument("--device", default=None, help="torch device (default: cuda if present)")
    r.add_argument("--trust-code", action="store_true",
                   help="rebuild an outside agent (a plugin's row): this imports and runs its "
                        "code, only at the source digest its file records; without it such a "
                        "row is refused")
    r.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads (of each worker: default 1)")
    timeout_argument(r)
    r.add_argument("--workers", type=int, default=None,
                   help="processes replaying the episodes (default: the cores, capped by the "
                        "episodes; 1: this process)")
    r.set_defaults(func=_verify)
    p = sub.add_parser("ship", help="add the acting weights of a results file's checkpoint to "
                       "<dir>/checkpoints, where verify finds them by the file's digest")
    p.add_argument("file", help="a results file that records its checkpoint's digest")
    p.add_argument("--checkpoint", required=True, help="the checkpoint the file evaluated")
    p.add_argument("--dir", default="leaderboard", help="leaderboard folder")
    p.set_defaults(func=_ship)
