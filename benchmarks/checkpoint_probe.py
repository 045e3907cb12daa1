"""What a DreamerfD agent gets right: cloning accuracy and closed-loop success, of a trained
checkpoint or (``--pretrain``) of a new agent right after its demonstration-only pretraining.

1. On fresh demonstrations (seeds no run uses), the actor's greedy action from the posterior
   of each demonstration step: the demonstrator's own action (exact) or one of its equally good
   actions (in the tie set, :func:`~needlebench.agents.scripted.equally_good`);
2. closed-loop success on ``--episodes`` fresh episodes, greedy (the default evaluation) and
   with sampled actions, so the two are compared on the same episodes.

    python benchmarks/checkpoint_probe.py CHECKPOINT [--demo-steps 1500] [--episodes 20]

``--pretrain`` builds the agent instead (``--agent``, ``--preset``, ``--set``), collects
``--train-demo-steps`` demonstrations as a training run does (the seed's own) and runs the
preset's ``pretrain_updates`` on them, then probes it: a change that breaks cloning shows in
minutes instead of a 46-minute run::

    python benchmarks/checkpoint_probe.py --pretrain [--preset small] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time

import torch
import torch.nn.functional as F

import needlebench  # noqa: F401
from needlebench.agents.demos import collect_demos
from needlebench.agents.dreamer.agent import WM_ACTIONS
from needlebench.agents.dreamer.nets import scale_image
from needlebench.agents.overrides import parse_set
from needlebench.agents.registry import from_checkpoint, make_agent
from needlebench.agents.replay import Replay
from needlebench.protocols.runner import env_factory, evaluate
from needlebench.protocols.specs import PROTOCOLS
from needlebench.seeds import PROBE_SEED, demo_seed
from needlebench.tasks.actions import IDLE
from needlebench.tasks.registry import DEFAULT_TASK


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


def pretrained(args, make_env_of) -> tuple:
    """A new agent after its preset's demonstration-only pretraining, and what it was."""
    agent = make_agent(args.agent, args.seed, args.preset, "cpu", parse_set(args.set))
    with tempfile.TemporaryDirectory() as tmp:
        demos = collect_demos(make_env_of(agent), args.train_demo_steps, tmp, agent.obs_mode,
                              demo_seed(args.seed), sets=agent.cfg.bc_set)
    burst = [agent.update(Replay(), demos) for _ in range(agent.cfg.pretrain_updates)]
    return agent, (f"{args.preset} {' '.join(args.set)}: {agent.cfg.pretrain_updates} updates "
                   f"on {len(demos)} demo steps, bc_loss "
                   f"{burst[-1].get('bc_loss', float('nan')):.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", nargs="?", help="a trained checkpoint (or --pretrain)")
    parser.add_argument("--demo-steps", type=int, default=1500, help="fresh demonstrations")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--task", default=DEFAULT_TASK)
    parser.add_argument("--pretrain", action="store_true",
                        help="probe a new agent after its pretraining instead")
    parser.add_argument("--agent", default="dreamerfd")
    parser.add_argument("--preset", default="small")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--train-demo-steps", type=int,
                        default=PROTOCOLS["quick-train"].demo_steps)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    if (args.checkpoint is None) != args.pretrain:
        parser.error("give a CHECKPOINT or --pretrain (one of them)")
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    if args.pretrain:
        agent, what = pretrained(args, lambda a: env_factory(args.task, a))
    else:
        agent, what = from_checkpoint(args.checkpoint, device="cpu"), args.checkpoint
    make_env = env_factory(args.task, agent)
    with tempfile.TemporaryDirectory() as tmp:
        demos = collect_demos(make_env, args.demo_steps, tmp, agent.obs_mode, PROBE_SEED,
                              sets=True)
    exact, in_set, n = cloning_accuracy(agent, demos)
    print(f"{what}: {n} fresh demonstration decisions: exact {exact:.3f}, "
          f"in the tie set {in_set:.3f}")
    for mode, wins in greedy_and_sampled(agent, make_env, args.episodes).items():
        print(f"closed loop, {mode} actions: {wins}/{args.episodes}")
    print(f"{time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
