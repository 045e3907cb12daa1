"""DreamerfD training speed: gradient updates per second and policy-step latency per preset.

    python benchmarks/dreamer_speed.py [--presets tiny small paper] [--device cpu|cuda]

Batches come from a small synthetic replay of DSA-shaped episodes (speed does not depend on
content); an update includes the policy and demonstration batches, as in DreamerfD.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from needlebench.agents.dreamer.agent import Dreamer
from needlebench.agents.dreamer.config import preset
from needlebench.agents.dreamer.replay import Replay


def synthetic_replay(steps: int = 400, seed: int = 0) -> Replay:
    rng = np.random.default_rng(seed)
    replay = Replay()
    for start in range(0, steps, 50):
        n = 50
        replay.add_episode({
            "image": rng.integers(0, 255, (n, 64, 64, 3), dtype=np.uint8),
            "scalars": np.zeros((n, 5), np.float32),
            "action": rng.integers(0, 10, n), "reward": np.full(n, -0.001, np.float32),
            "is_first": np.arange(n) == 0, "is_last": np.arange(n) == n - 1,
            "is_terminal": np.zeros(n, bool),
        }, save=False)
    return replay


def measure(name: str, device: str, updates: int) -> tuple[float, float]:
    agent = Dreamer(preset(name), device=device)
    replay = synthetic_replay()
    agent.update(replay, replay)  # warm-up (allocations, cuDNN autotuning)
    if device == "cuda":
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(updates):
        agent.update(replay, replay)
    if device == "cuda":
        torch.cuda.synchronize()
    ups = updates / (time.perf_counter() - t0)
    obs = np.zeros((64, 64, 3), np.uint8)
    agent.reset()
    agent.act(obs)
    t0 = time.perf_counter()
    for _ in range(50):
        agent.act(obs)
    latency = (time.perf_counter() - t0) / 50 * 1e3
    return ups, latency


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--presets", nargs="+", default=["tiny", "small", "paper"])
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--updates", type=int, default=0, help="per preset (0: by preset)")
    args = parser.parse_args()
    default = {"tiny": 50, "small": 20, "paper": 3 if args.device == "cpu" else 100}
    print(f"device {args.device}, torch {torch.__version__}, threads {torch.get_num_threads()}")
    print(f"{'preset':8s} {'updates/s':>10s} {'act ms':>8s}")
    for name in args.presets:
        ups, latency = measure(name, args.device, args.updates or default[name])
        print(f"{name:8s} {ups:10.2f} {latency:8.2f}")


if __name__ == "__main__":
    main()
