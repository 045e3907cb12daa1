"""The cloners' costs: one update, one acting step, and labelled collection (env step +
demonstrator label, split into reset, step and label), with one torch thread.

    python benchmarks/cloning_speed.py --set depth=32 [--json PATH]
"""

from __future__ import annotations

import argparse
import time

import torch
from report import Record

from needlebench.agents.cloning.data import Labelled, labelled_episode
from needlebench.agents.overrides import parse_set
from needlebench.agents.registry import make_agent
from needlebench.agents.scripted import ScriptedAgent
from needlebench.protocols.episodes import env_factory
from needlebench.seeds import PROBE_SEED
from needlebench.tasks.registry import DEFAULT_TASK


class _Timed:
    """Wraps the env and the demonstrator to split a labelled episode's time."""

    def __init__(self, inner, times: dict, key: str) -> None:
        self.inner, self.times, self.key = inner, times, key

    def __getattr__(self, name):
        attr = getattr(self.inner, name)
        if name not in ("reset", "step", "act"):
            return attr

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            out = attr(*args, **kwargs)
            self.times[name] = self.times.get(name, 0.0) + time.perf_counter() - t0
            self.times[f"n_{name}"] = self.times.get(f"n_{name}", 0) + 1
            return out
        return timed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agent", default="dagger", choices=["bc", "dagger"])
    p.add_argument("--preset", default="cpu")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--updates", type=int, default=50)
    p.add_argument("--json", default=None, help="also write the numbers here")
    args = p.parse_args()
    record = Record()
    torch.set_num_threads(1)
    agent = make_agent(args.agent, preset=args.preset, overrides=parse_set(args.set))
    times: dict = {}
    env = _Timed(env_factory(DEFAULT_TASK, agent)(), times, "env")
    expert = _Timed(ScriptedAgent(), times, "expert")
    expert.inner.bind(env.inner)
    expert.bind = lambda e: None
    data = Labelled()
    t0 = time.perf_counter()
    for k in range(args.episodes):
        labelled_episode(env, expert, data, PROBE_SEED + k)
    total = time.perf_counter() - t0
    n = len(data)
    print(f"labelled collection: {n} steps in {args.episodes} episodes, {1e3 * total / n:.2f} ms "
          f"a step: reset {1e3 * times['reset'] / times['n_reset']:.1f} ms an episode "
          f"({100 * times['reset'] / total:.0f} % of the time), env step "
          f"{1e3 * times['step'] / times['n_step']:.2f} ms, label "
          f"{1e3 * times['act'] / times['n_act']:.2f} ms")
    agent.data = data
    agent.fit(3)
    t0 = time.perf_counter()
    agent.fit(args.updates)
    update = (time.perf_counter() - t0) / args.updates
    obs, _ = env.inner.reset(seed=PROBE_SEED)
    agent.reset()
    agent.act(obs)
    t0 = time.perf_counter()
    for _ in range(200):
        agent.act(obs)
    act = (time.perf_counter() - t0) / 200
    print(f"{args.agent} ({args.preset}, {dict(parse_set(args.set))}): update of "
          f"{agent.cfg.batch} {1e3 * update:.1f} ms, policy step {1e3 * act:.2f} ms")
    print(f"a quick-train run's updates ({agent.cfg.bc_updates} + 10 x {agent.cfg.round_updates}): "
          f"{(agent.cfg.bc_updates + 10 * agent.cfg.round_updates) * update / 60:.1f} min")
    record.save(args.json, {
        "agent": args.agent, "preset": args.preset, "overrides": dict(parse_set(args.set)),
        "batch": agent.cfg.batch, "update_ms": 1e3 * update, "act_ms": 1e3 * act,
        "collection_ms": 1e3 * total / n, "collection_steps": n, "episodes": args.episodes,
        "reset_ms": 1e3 * times["reset"] / times["n_reset"],
        "env_step_ms": 1e3 * times["step"] / times["n_step"],
        "label_ms": 1e3 * times["act"] / times["n_act"]})
    env.inner.close()


if __name__ == "__main__":
    main()
