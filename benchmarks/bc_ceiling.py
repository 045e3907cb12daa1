"""Single-frame behaviour cloning from DSA images: what a supervised cloner reaches.

Trains DreamerfD's own image encoder plus an MLP head, by plain supervised learning, to
predict the demonstrator's next action from one DSA frame (no world model, no recurrence:
the action history would let a cloner copy its previous action instead of looking). Episodes
are split 80 / 20. Prints held-out accuracy two ways: exact (the action the demonstrator took)
and on its tie set (any of its equally good actions, :func:`~needlebench.agents.scripted.
equally_good`; its moves commute, so most decisions have several), and the greedy closed-loop
success under the Virtual Clutch. Exact accuracy is capped by the ties, not by sight: it is
not a perception ceiling. ``--sets`` trains on the tie sets (−log Σ π) instead.

    python benchmarks/bc_ceiling.py [--demo-steps 8000] [--updates 3000] [--depth 16] [--sets]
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
from needlebench.seeds import PROBE_SEED
from needlebench.tasks.actions import N_ACTIONS
from needlebench.tasks.wrappers import VirtualClutch

TASK, H_CLUTCH = "NeedlePick-Standard-v0", 6


def make_env() -> gym.Env:
    return VirtualClutch(gym.make(TASK, obs_mode="dsa"), H_CLUTCH)


def frames(replay) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
    """(image, next demonstrated action, its tie set as N_ACTIONS flags, episode index) for
    every non-idle decision."""
    images, actions, sets, episode = [], [], [], []
    for i, ep in enumerate(replay.episodes):
        for t in range(len(ep["action"]) - 1):
            if ep["action"][t + 1] < N_ACTIONS:
                images.append(ep["image"][t])
                actions.append(ep["action"][t + 1])
                sets.append((int(ep["good"][t + 1]) >> np.arange(N_ACTIONS)) & 1)
                episode.append(i)
    x = scale_image(np.array(images))
    return (x, torch.as_tensor(np.array(actions)).long(), torch.as_tensor(np.array(sets)).bool(),
            np.array(episode))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--demo-steps", type=int, default=8000)
    parser.add_argument("--updates", type=int, default=3000)
    parser.add_argument("--depth", type=int, default=16, help="encoder cnn_depth")
    parser.add_argument("--sets", action="store_true", help="train on the tie sets")
    parser.add_argument("--episodes", type=int, default=30, help="closed-loop episodes")
    args = parser.parse_args()
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        x, y, good, episode = frames(collect_demos(make_env, args.demo_steps, tmp, "dsa",
                                                   sets=True))
    test = episode % 5 == 0
    train_idx, test_idx = np.flatnonzero(~test), np.flatnonzero(test)
    encoder = ConvEncoder(args.depth)
    head = MLP(encoder.out_dim, N_ACTIONS, 128, 2)
    policy = torch.nn.Sequential(encoder, head)
    opt = torch.optim.Adam(policy.parameters(), 1e-3)
    for _ in range(args.updates):
        idx = rng.choice(train_idx, 64)
        logp = policy(x[idx]).log_softmax(-1)
        if args.sets:
            loss = -logp.masked_fill(~good[idx], float("-inf")).logsumexp(-1).mean()
        else:
            loss = F.nll_loss(logp, y[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = policy(x[test_idx]).argmax(-1)
        exact = float((pred == y[test_idx]).float().mean())
        in_set = float(good[test_idx].gather(1, pred[:, None]).float().mean())
        train_pred = policy(x[train_idx[:len(test_idx)]]).argmax(-1)
        train_exact = float((train_pred == y[train_idx[:len(test_idx)]]).float().mean())
        env, wins = make_env(), 0
        for k in range(args.episodes):
            obs, _ = env.reset(seed=PROBE_SEED + k)
            done = False
            while not done:
                image = scale_image(obs)[None]
                obs, _, terminated, truncated, info = env.step(int(policy(image).argmax()))
                done = terminated or truncated
            wins += bool(info["is_success"])
        env.close()
    majority = np.bincount(y[test_idx].numpy()).max() / len(test_idx)
    ties = float((good[test_idx].sum(-1) >= 2).float().mean())
    print(f"demo steps {args.demo_steps}, decisions train {len(train_idx)} / held out "
          f"{len(test_idx)} ({ties:.2f} with ties), encoder depth {args.depth}, "
          f"{args.updates} updates, trained on {'tie sets' if args.sets else 'actions'}")
    print(f"held-out accuracy: exact {exact:.3f} (train {train_exact:.3f}; majority class "
          f"{majority:.3f}), in the tie set {in_set:.3f}")
    print(f"closed-loop greedy success: {wins}/{args.episodes}")


if __name__ == "__main__":
    main()
