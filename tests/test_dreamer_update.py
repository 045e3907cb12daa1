"""The authors' train call (``update="authors"``) against ``"fused"``, on ``tiny``."""

from collections import Counter

import numpy as np
import pytest
import torch

from needlebench.agents.dreamer.agent import Dreamer
from needlebench.agents.dreamer.config import PRESETS
from needlebench.agents.replay import Replay


def constant_replay(value: int, steps: int = 100) -> Replay:
    """Episodes whose every image pixel is ``value``: a batch shows where it was drawn."""
    replay = Replay()
    for _ in range(0, steps, 25):
        n = 25
        replay.add_episode({
            "image": np.full((n, 64, 64, 3), value, np.uint8),
            "scalars": np.zeros((n, 5), np.float32), "action": np.arange(n) % 10,
            "reward": np.full(n, -0.001, np.float32), "is_first": np.arange(n) == 0,
            "is_last": np.arange(n) == n - 1, "is_terminal": np.zeros(n, bool),
        }, save=False)
    return replay


def _agent(update: str, **changes) -> Dreamer:
    torch.manual_seed(0)
    return Dreamer(PRESETS["tiny"].replace(update=update, **changes), seed=0)


def _count_steps(agent: Dreamer) -> Counter:
    counts = Counter()
    for name, opt in (("model", agent.wm.opt), ("actor", agent.ac.opt_actor),
                      ("critic", agent.ac.opt_critic)):
        def counted(*args, _step=opt.step, _name=name, **kwargs):
            counts[_name] += 1
            return _step(*args, **kwargs)
        opt.step = counted
    return counts


@pytest.mark.parametrize("update, steps", [("authors", 2), ("fused", 1)])
def test_one_call_makes_this_many_optimiser_steps_per_network(update, steps):
    agent = _agent(update)
    counts = _count_steps(agent)
    agent.update(constant_replay(0), constant_replay(255))
    assert counts == {"model": steps, "actor": steps, "critic": steps}


def test_the_second_world_model_step_sees_only_demonstrations_and_bc_enters_both_actor_steps():
    agent = _agent("authors")  # the policy batch also draws demonstration episodes
    seen, demo_args = [], []
    wm_step, ac_step = agent.wm.train_step, agent.ac.train_step

    def wm_spy(batches):
        seen.append({name: float(b["image"].mean()) for name, b in batches.items()})
        return wm_step(batches)

    def ac_spy(wm, start, cont0, demo):
        demo_args.append(demo)
        return ac_step(wm, start, cont0, demo)

    agent.wm.train_step, agent.ac.train_step = wm_spy, ac_spy
    metrics = agent.update(constant_replay(0), constant_replay(255))
    assert [set(s) for s in seen] == [{"policy"}, {"demo"}]
    assert seen[1]["demo"] == 0.5  # images scaled to [-0.5, 0.5]: demonstration pixels only
    assert len(demo_args) == 2 and all(d is not None for d in demo_args)
    assert float(demo_args[0][1]["image"].mean()) == 0.5  # BC on the demonstration batch
    assert metrics["bc_loss"] > 0 and metrics["demo_start/bc_loss"] > 0


def test_the_slow_critic_is_a_hard_copy_every_100_critic_steps():
    agent = _agent("authors")
    policy, demos = constant_replay(0), constant_replay(255)

    def same() -> bool:
        return all(torch.equal(a, b) for a, b in zip(agent.ac.critic.state_dict().values(),
                                                     agent.ac.slow_critic.state_dict().values()))

    for _ in range(49):  # 98 critic steps
        agent.update(policy, demos)
    assert agent.ac.updates == 98 and not same()
    agent.update(policy, demos)
    assert agent.ac.updates == 100 and same()


def test_paper_runs_the_authors_schedule():
    paper = PRESETS["paper"]
    assert (paper.update, paper.pretrain_updates, paper.train_every, paper.train_updates) == (
        "authors", 0, 50, 100)
    ratio = PRESETS["cpu-authors"]
    assert (ratio.update, ratio.pretrain_updates, ratio.train_updates) == ("authors", 0, 100)
    assert (ratio.batch, ratio.cnn_depth, ratio.deter) == (16, 16, 128)  # cpu's networks
    with pytest.raises(ValueError, match="update must be one of authors, fused"):
        PRESETS["tiny"].replace(update="joint")
