"""What a trained DreamerfD checkpoint gets right: cloning accuracy and closed-loop success.

1. On fresh demonstrations (seeds no run uses), the actor's greedy action from the posterior
   of each demonstration step: the demonstrator's own action (exact) or one of its equally good
   actions (in the tie set, :func:`~needlebench.agents.scripted.equally_good`);
2. closed-loop success on ``--episodes`` fresh episodes, greedy (the default evaluation) and
   with sampled actions, so the two are compared on the same episodes.

    python benchmarks/checkpoint_probe.py CHECKPOINT [--demo-steps 1500] [--episodes 20]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile

import torch
import torch.nn.functional as F

import needlebench  # noqa: F401
from needlebench.agents.base import Agent
from needlebench.agents.demos import collect_demos
from needlebench.agents.dreamer.agent import WM_ACTIONS
from needlebench.agents.dreamer.nets import scale_image
from needlebench.agents.replay import Replay
from needlebench.protocols.runner import env_factory, evaluate
from needlebench.seeds import PROBE_SEED
from needlebench.tasks.actions import IDLE


def cloning_accuracy(agent, demos: Replay) -> tuple[float, float, int]:
    exact = in_set = total = 0
    for ep in demos.episodes:
        e = {k: torch.as_tensor(v)[None] for k, v in ep.items()}
        first = e["is_first"].float()
        action = F.one_hot(e["action"].long(), WM_ACTIONS).float() * (1 - first).unsqueeze(-1)
        with torch.no_grad():
            embed = agent.wm.embed(scale_image(e["image"]), e["scalars"].float())
            post, _ = agent.wm.rssm.observe(embed, action, first)
            pred = agent.actor(agent.wm.rssm.feat(post)).argmax(-1)[0, :-1]
        target, good = e["action"][0, 1:], e["good"][0, 1:]
        valid = target < IDLE
        exact += int((pred[valid] == target[valid]).sum())
        in_set += int(((good[valid] >> pred[valid]) & 1).sum())
        total += int(valid.sum())
    return exact / total, in_set / total, total


def success(agent, make_env, episodes: int) -> int:
    """Successes on ``episodes`` fresh episodes (the runner's own evaluation loop)."""
    env = make_env()
    try:
        seeds = [PROBE_SEED + k for k in range(episodes)]
        return sum(e["success"] for e in evaluate(agent, env, seeds))
    finally:
        env.close()


def greedy_and_sampled(agent, make_env, episodes: int) -> dict[str, int]:
    """:func:`success` greedily, then with sampled actions as in training, on the same
    episodes (the agent is left sampling)."""
    wins = {}
    for sample in (False, True):
        agent.cfg = dataclasses.replace(agent.cfg, eval_sample=sample)
        wins["sampled" if sample else "greedy"] = success(agent, make_env, episodes)
    return wins


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--demo-steps", type=int, default=1500)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--task", default="NeedlePick-Standard-v0")
    args = parser.parse_args()
    agent = Agent.from_checkpoint(args.checkpoint, device="cpu")
    make_env = env_factory(args.task, agent)
    with tempfile.TemporaryDirectory() as tmp:
        demos = collect_demos(make_env, args.demo_steps, tmp, agent.obs_mode, PROBE_SEED,
                              sets=True)
    exact, in_set, n = cloning_accuracy(agent, demos)
    print(f"{args.checkpoint}: {n} fresh demonstration decisions: exact {exact:.3f}, "
          f"in the tie set {in_set:.3f}")
    for mode, wins in greedy_and_sampled(agent, make_env, args.episodes).items():
        print(f"closed loop, {mode} actions: {wins}/{args.episodes}")


if __name__ == "__main__":
    main()
