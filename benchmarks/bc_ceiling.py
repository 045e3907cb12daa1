"""How well can anything clone the demonstrator from DSA images? A supervised ceiling.

Trains DreamerfD's own image encoder plus an MLP head, by plain supervised learning, to
predict the demonstrator's next action from one DSA frame (no world model, no recurrence:
the action history would let a cloner copy its previous action instead of looking). Episodes
are split 80 / 20; prints held-out accuracy and the greedy closed-loop success of the
classifier under the Virtual Clutch.

    python benchmarks/bc_ceiling.py [--demo-steps 8000] [--updates 3000] [--depth 8]
"""

from __future__ import annotations

import argparse
import tempfile

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F

import needlebench  # noqa: F401
from needlebench.agents.demos import collect_demos
from needlebench.agents.dreamer.nets import MLP, ConvEncoder, scale_image
from needlebench.tasks.needle_pick import N_ACTIONS
from needlebench.tasks.wrappers import VirtualClutch

TASK, H_CLUTCH = "NeedlePick-Standard-v0", 6


def make_env() -> gym.Env:
    return VirtualClutch(gym.make(TASK, obs_mode="dsa"), H_CLUTCH)


def frames(replay) -> tuple[torch.Tensor, torch.Tensor, np.ndarray]:
    """(image, next demonstrated action, episode index) for every non-idle decision."""
    images, actions, episode = [], [], []
    for i, ep in enumerate(replay.episodes):
        for t in range(len(ep["action"]) - 1):
            if ep["action"][t + 1] < N_ACTIONS:
                images.append(ep["image"][t])
                actions.append(ep["action"][t + 1])
                episode.append(i)
    x = scale_image(np.array(images))
    return x, torch.as_tensor(np.array(actions)).long(), np.array(episode)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--demo-steps", type=int, default=8000)
    parser.add_argument("--updates", type=int, default=3000)
    parser.add_argument("--depth", type=int, default=8, help="encoder cnn_depth")
    parser.add_argument("--episodes", type=int, default=30, help="closed-loop episodes")
    args = parser.parse_args()
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        x, y, episode = frames(collect_demos(make_env, args.demo_steps, tmp, "dsa"))
    test = episode % 5 == 0
    train_idx, test_idx = np.flatnonzero(~test), np.flatnonzero(test)
    encoder = ConvEncoder(args.depth)
    head = MLP(encoder.out_dim, N_ACTIONS, 128, 2)
    policy = torch.nn.Sequential(encoder, head)
    opt = torch.optim.Adam(policy.parameters(), 1e-3)
    for _ in range(args.updates):
        idx = rng.choice(train_idx, 64)
        loss = F.cross_entropy(policy(x[idx]), y[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        accuracy = lambda idx: float((policy(x[idx]).argmax(-1) == y[idx]).float().mean())  # noqa: E731
        train_acc, test_acc = accuracy(train_idx[:len(test_idx)]), accuracy(test_idx)
        env, wins = make_env(), 0
        for k in range(args.episodes):
            obs, _ = env.reset(seed=1_000_000 + k)
            done = False
            while not done:
                image = scale_image(obs)[None]
                obs, _, terminated, truncated, info = env.step(int(policy(image).argmax()))
                done = terminated or truncated
            wins += bool(info["is_success"])
        env.close()
    majority = np.bincount(y[test_idx].numpy()).max() / len(test_idx)
    print(f"demo steps {args.demo_steps}, decisions train {len(train_idx)} / held out "
          f"{len(test_idx)}, encoder depth {args.depth}, {args.updates} updates")
    print(f"accuracy: train {train_acc:.3f}, held out {test_acc:.3f} (majority class "
          f"{majority:.3f})")
    print(f"closed-loop greedy success: {wins}/{args.episodes}")


if __name__ == "__main__":
    main()
