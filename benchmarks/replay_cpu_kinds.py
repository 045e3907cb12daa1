"""Does a replay match on another kind of CPU? Replays a results file from a checkpoint with
torch's and oneDNN's and MKL's vector instructions capped, as an older CPU would run them.

The machines that make and verify results differ (AVX-512 on one, AVX2 on the next). One
machine cannot be another, but it can run the same replay with fewer instructions: each
variant below is a fresh process whose kernels dispatch to that level
(``ATEN_CPU_CAPABILITY``, ``ONEDNN_MAX_CPU_ISA``, ``MKL_ENABLE_INSTRUCTIONS``); each prints
the level torch reports and whether every episode replayed as the file has it.

    python benchmarks/replay_cpu_kinds.py FILE [--checkpoint DIR] [--episodes 10]

``--checkpoint``: the checkpoint or shipped weights (default: the one shipped in
``leaderboard/checkpoints`` for the file's digest). Writes nothing (no verification record).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

VARIANTS = {  # name: environment
    "native": {},
    "avx2": {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2",
             "MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "default (no vector kernels)": {"ATEN_CPU_CAPABILITY": "default",
                                    "ONEDNN_MAX_CPU_ISA": "SSE41",
                                    "MKL_ENABLE_INSTRUCTIONS": "SSE4_2"},
}

CHILD = """
import json, sys, torch
from needlebench.leaderboard.verify import Mismatch, verify
file, checkpoint, episodes, board = sys.argv[1:5]
out = {"capability": torch.backends.cpu.get_cpu_capability()}
try:
    done = verify(file, None if checkpoint == "-" else checkpoint, int(episodes), dir=board,
                  workers=1, threads=1)
    out.update(matched=len(done.episodes), replayed=len(done.episodes))
except Mismatch as exc:
    out.update(mismatch=str(exc))
print(json.dumps(out))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file")
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--dir", default="leaderboard", help="where shipped checkpoints are")
    args = parser.parse_args()
    checkpoint = args.checkpoint
    if checkpoint is None:
        from needlebench.leaderboard.shipped import find

        digest = json.load(open(args.file)).get("checkpoint")
        found = find(args.dir, digest) if digest else None
        if found is None:
            raise SystemExit(f"no shipped checkpoint in {args.dir} for {args.file}")
        checkpoint = str(found)
    rows = {}
    with tempfile.TemporaryDirectory() as board:  # not the file's board: no record written
        for name, extra in VARIANTS.items():
            env = {**os.environ, "OMP_NUM_THREADS": "1", **extra}
            proc = subprocess.run([sys.executable, "-c", CHILD, args.file, checkpoint,
                                   str(args.episodes), board], env=env, capture_output=True,
                                  text=True)
            line = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ""
            rows[name] = json.loads(line) if line.startswith("{") else {
                "error": proc.stderr.strip().splitlines()[-1:]}
            print(f"{name:28s} {json.dumps(rows[name])}", flush=True)
    print(json.dumps({"file": os.path.basename(args.file), "checkpoint": checkpoint,
                      "variants": rows}))


if __name__ == "__main__":
    main()
