import gymnasium as gym
import numpy as np
import pytest
from conftest import run_episode

from needlebench.agents.scripted import ScriptedAgent, equally_good, plan
from needlebench.rollout import rollout
from needlebench.tasks.actions import TOGGLE, X_MINUS, Y_MINUS, YAW_MINUS, YAW_PLUS, Z_MINUS, Z_PLUS


@pytest.mark.parametrize("task, floor", [
    ("NeedlePick-Standard-v0", 0.95),
    ("NeedlePick-Small-v0", 0.90),
    ("NeedlePick-Large-v0", 0.90),
    ("NeedlePick-Irregular1-v0", 0.90),
    ("NeedlePick-Irregular2-v0", 0.90),
    ("NeedlePick-Random-v0", 0.90),
])
def test_scripted_demonstrator_success(make_env, task, floor):
    env = make_env(task)
    agent = ScriptedAgent(env)
    lengths = []
    for seed in range(100):
        _, rewards, infos = run_episode(env, agent.act, seed=1000 + seed)
        if infos[-1]["is_success"]:
            lengths.append(len(rewards))
    assert len(lengths) / 100 >= floor
    assert np.median(lengths) <= 30


def test_plan_phases():
    arc = np.linspace(0, 10, 11)
    points = np.stack([np.linspace(-5, 5, 11), np.zeros(11), np.full(11, 0.5)], 1)
    tangents = np.tile([1.0, 0.0, 0.0], (11, 1))
    args = (points, tangents, arc, 0.5)
    assert plan(np.array([0, 0, 8.0]), 0.0, False, True, *args) == Z_PLUS  # grasped: lift
    assert plan(np.array([0, 0, 0.2]), np.pi / 2, True, False, *args) == TOGGLE  # missed: open
    # Wire along x needs jaws opening along y: yaw 90° from 0° means rotating (yaw+).
    assert plan(np.array([0, 0, 10.0]), 0.0, False, False, *args) in (YAW_MINUS, YAW_PLUS)
    assert plan(np.array([0, 0, 10.0]), np.pi / 2, False, False, *args) == Z_MINUS  # aligned
    assert plan(np.array([0, 0, 0.2]), np.pi / 2, False, False, *args) == TOGGLE  # at the bottom
    assert plan(np.array([0, 6.0, 10.0]), np.pi / 2, False, False, *args) == Y_MINUS
    assert plan(np.array([0, 6.0, 1.0]), np.pi / 2, False, False, *args) == Z_PLUS  # too low
    assert plan(np.array([0, 6.0, 10.0]), 0.0, False, False, *args) == Y_MINUS  # lateral first


def test_plan_follows_a_fixed_axis_order_to_one_grasp_point():
    """x before y before yaw, towards the middle of the wire, whatever the offsets' sizes."""
    arc = np.linspace(0, 10, 11)
    points = np.stack([np.linspace(-5, 5, 11), np.zeros(11), np.full(11, 0.5)], 1)
    tangents = np.tile([1.0, 0.0, 0.0], (11, 1))
    args = (points, tangents, arc, 0.5)
    # 2 mm off in x, 8 mm in y: x first (the old planner moved along the larger offset, y).
    assert plan(np.array([2.0, 8.0, 10.0]), np.pi / 2, False, False, *args) == X_MINUS
    assert plan(np.array([0.0, 8.0, 10.0]), 0.0, False, False, *args) == Y_MINUS
    # The grasp point is the middle of the wire, not the nearest point: from above x = 4 the
    # demonstrator still goes to x = 0.
    assert plan(np.array([4.0, 0.0, 10.0]), np.pi / 2, False, False, *args) == X_MINUS


def test_equally_good_actions_are_the_commuting_moves():
    arc = np.linspace(0, 10, 11)
    points = np.stack([np.linspace(-5, 5, 11), np.zeros(11), np.full(11, 0.5)], 1)
    tangents = np.tile([1.0, 0.0, 0.0], (11, 1))
    needle = (points, tangents, arc, 0.5)
    # Off by one step in x and y, yaw aligned, high up: x, y and z− all shorten the approach.
    assert equally_good(np.array([2.0, 2.0, 10.0]), np.pi / 2, needle) == [X_MINUS, Y_MINUS,
                                                                          Z_MINUS]
    # Aligned above the grasp: only descending; at the bottom: only closing the jaw.
    assert equally_good(np.array([0.0, 0.0, 10.0]), np.pi / 2, needle) == [Z_MINUS]
    assert equally_good(np.array([0.0, 0.0, 0.0]), np.pi / 2, needle) == [TOGGLE]
    # Its own choice is always in the set, on real episodes too.
    env = gym.make("NeedlePick-Standard-v0", obs_mode="state")
    agent = ScriptedAgent(env)

    def act(obs):
        action = agent.act()
        assert action in agent.equally_good()
        return action

    assert rollout(env, act, 3)[0]["length"] > 0
    env.close()


def test_low_approach_descends_to_the_safe_height_before_it_aligns():
    arc = np.linspace(0, 10, 11)
    points = np.stack([np.linspace(-5, 5, 11), np.zeros(11), np.full(11, 0.5)], 1)
    tangents = np.tile([1.0, 0.0, 0.0], (11, 1))
    args = (points, tangents, arc, 0.5)
    low = {"approach": "low"}
    assert plan(np.array([2.0, 8.0, 10.0]), np.pi / 2, False, False, *args, **low) == Z_MINUS
    assert plan(np.array([2.0, 8.0, 4.0]), np.pi / 2, False, False, *args, **low) == X_MINUS
    assert plan(np.array([2.0, 8.0, 1.0]), np.pi / 2, False, False, *args, **low) == Z_PLUS
    assert plan(np.array([0.0, 0.0, 10.0]), np.pi / 2, False, False, *args, **low) == Z_MINUS
    with pytest.raises(ValueError, match="approach must be one of high, low, got 'side'"):
        ScriptedAgent(approach="side")


@pytest.mark.parametrize("task", ["NeedlePick-Standard-v1", "NeedlePick-Random-v1"])
def test_low_approach_succeeds_and_aligns_low(make_env, task):
    env = make_env(task)
    agent = ScriptedAgent(env, approach="low")
    heights, wins = [], 0
    for seed in range(30):
        env.reset(seed=2000 + seed)
        for _ in range(100):
            action = agent.act()
            if action not in (Z_MINUS, Z_PLUS, TOGGLE):
                heights.append(env.unwrapped.scene.tip[2])
            assert action in agent.equally_good()
            *_, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        wins += info["is_success"]
    assert wins == 30
    assert max(heights) < 5.0  # every x, y and yaw move at the safe height (3-5 mm)
