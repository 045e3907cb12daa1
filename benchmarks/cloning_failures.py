"""Where a trained policy leaves the demonstrator: its episodes on fresh (probe) seeds, with
the demonstrator's action (at the cloner's ``approach``) computed at every state the policy
visits (``--temperature``: a cloner's acting temperature instead of its own, 0 greedy).

Prints the confusion of (demonstrator, policy) actions over the visited states, and one line
per episode: outcome, length, how often the policy disagreed, and the most frequent
disagreement.

    python benchmarks/cloning_failures.py runs/dagger-...-s0/checkpoint --episodes 20
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np
import torch

from needlebench.agents.registry import from_checkpoint
from needlebench.agents.scripted import ScriptedAgent
from needlebench.protocols.runner import env_factory
from needlebench.rollout import rollout
from needlebench.seeds import PROBE_SEED
from needlebench.tasks.actions import ACTION_NAMES
from needlebench.tasks.registry import DEFAULT_TASK


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoint")
    p.add_argument("--task", default=DEFAULT_TASK)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--temperature", type=float, default=None)
    args = p.parse_args()
    torch.set_num_threads(1)
    agent = from_checkpoint(args.checkpoint)
    if args.temperature is not None:
        agent.cfg = agent.cfg.replace(temperature=args.temperature)
    env = env_factory(args.task, agent)()
    expert = ScriptedAgent(env, approach=getattr(agent.cfg, "approach", "high"))
    confusion = np.zeros((9, 9), int)
    wins = 0
    for k in range(args.episodes):
        agent.reset()
        wrong, t = Counter(), [0]

        def act(obs, wrong=wrong, t=t) -> int:
            want, got = expert.act(), agent.act(obs)
            confusion[want, got] += 1
            if want != got and t[0] >= agent.h_clutch:
                wrong[(ACTION_NAMES[want], ACTION_NAMES[got])] += 1
            t[0] += 1
            return got

        episode, _ = rollout(env, act, PROBE_SEED + k)
        wins += episode["success"]
        scene = env.unwrapped.scene
        top = ", ".join(f"{w}->{g} x{n}" for (w, g), n in wrong.most_common(2))
        print(f"episode {k}: {'success' if episode['success'] else 'failure'} in "
              f"{episode['length']}, "
              f"{sum(wrong.values())} disagreements ({top}); tip z {scene.tip[2]:.1f} mm, "
              f"jaw {'closed' if scene.jaw_closed else 'open'}")
    print(f"success {wins}/{args.episodes}")
    print("confusion (rows: demonstrator, columns: policy):")
    print("          " + " ".join(f"{n:>6s}" for n in ACTION_NAMES))
    for i, row in enumerate(confusion):
        print(f"{ACTION_NAMES[i]:>10s}" + " ".join(f"{v:6d}" for v in row))


if __name__ == "__main__":
    main()
