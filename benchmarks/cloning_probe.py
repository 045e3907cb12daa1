"""What behaviour cloning reaches on N demonstration steps, against updates: cloning accuracy on
fresh demonstrations and closed-loop success on fresh episodes (probe seeds, which no run
uses), acting greedily and at the configuration's temperature, for one ``bc`` configuration.

    python benchmarks/cloning_probe.py --demo-steps 8000 --updates 1000,3000 --episodes 30 \
        --set frames=1
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from needlebench.agents.cloning.data import Labelled, label_demonstrations
from needlebench.agents.overrides import parse_set
from needlebench.agents.registry import make_agent
from needlebench.agents.scripted import ScriptedAgent
from needlebench.protocols.runner import env_factory, evaluate
from needlebench.seeds import PROBE_SEED, demo_seed
from needlebench.tasks.registry import DEFAULT_TASK


def collect(env, steps: int, seed: int, sets: bool = False, approach: str = "high") -> Labelled:
    data = Labelled()
    label_demonstrations(env, ScriptedAgent(env, approach=approach), data, steps, seed, sets)
    return data


def accuracy(agent, data: Labelled) -> str:
    """The acting weights' accuracy on ``data``'s labels; with ``aux``, also the mean absolute
    error of the predicted offset (x, y, z, yaw, in steps)."""
    a = data.arrays()
    obs = torch.as_tensor(a["obs"][data.history(np.arange(len(data)), agent.cfg.frames)])
    with torch.no_grad():
        out = agent.acting(obs, agent._extra(obs, torch.as_tensor(a["prev"])),
                           with_aux=agent.cfg.aux > 0)
    logits, text = out, ""
    if agent.cfg.aux > 0:
        logits, predicted = out
        error = np.nanmean(np.abs(predicted.numpy() - a["aux"]), axis=0)
        text = " (offset error " + "/".join(f"{e:.2f}" for e in error) + " steps)"
    return f"{(logits.argmax(-1).numpy() == a['label']).mean():.3f}{text}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default=DEFAULT_TASK)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--preset", default="cpu")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--demo-steps", type=int, default=8000)
    p.add_argument("--updates", default="3000", help="comma-separated totals to report at")
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--cache", type=Path, default=None, help="reuse demonstrations saved here")
    args = p.parse_args()
    torch.set_num_threads(1)
    agent = make_agent("bc", seed=args.seed, preset=args.preset, overrides=parse_set(args.set))
    env = env_factory(args.task, agent)()
    t0 = time.perf_counter()
    if args.cache is not None and args.cache.exists():
        agent.data = Labelled.load(args.cache)
    else:
        agent.data = collect(env, args.demo_steps, demo_seed(args.seed), agent.cfg.bc_set,
                             agent.cfg.approach)
        if args.cache is not None:
            agent.data.save(args.cache)
    fresh = collect(env, 1500, PROBE_SEED + 10**6, approach=agent.cfg.approach)
    print(f"{len(agent.data)} demonstration steps ({time.perf_counter() - t0:.0f} s); "
          f"config {dict(parse_set(args.set))}", flush=True)
    seeds = [PROBE_SEED + k for k in range(args.episodes)]
    done = 0
    for total in (int(u) for u in args.updates.split(",")):
        t0 = time.perf_counter()
        loss = agent.fit(total - done)  # one cosine schedule per stage
        fit_s, n, done = time.perf_counter() - t0, total - done, total
        wins = []
        for temperature in (0.0, agent.cfg.temperature):
            agent.cfg = agent.cfg.replace(temperature=temperature)
            wins.append(sum(e["success"] for e in evaluate(agent, env, seeds)))
        print(f"updates {total}: loss {loss:.3f}, accuracy train {accuracy(agent, agent.data)} "
              f"fresh {accuracy(agent, fresh)}, success greedy {wins[0]}/{len(seeds)}, "
              f"at temperature {agent.cfg.temperature:g} {wins[1]}/{len(seeds)} "
              f"({fit_s / max(1, n):.3f} s/update)", flush=True)


if __name__ == "__main__":
    main()
