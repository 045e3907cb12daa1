"""Held-out needles and the ``family-transfer`` protocol (check_env: test_env, every task)."""

import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest
from conftest import run_episode

from needlebench.agents.scripted import ScriptedAgent
from needlebench.protocols import results
from needlebench.protocols.runner import evaluate_checkpoint, train
from needlebench.protocols.specs import PROTOCOLS, TRANSFER_TASKS, Protocol
from needlebench.tasks.heldout import HELDOUT, heldout_needle
from needlebench.tasks.needle_spec import make_needle
from needlebench.tasks.needles import sample_needle
from needlebench.tasks.registry import HELDOUT_TASKS, TASKS


def shape(needle) -> dict[str, float]:
    """Scale-free descriptors of a centreline: net and total turning (degrees), the straight
    fraction of its length, the spread of curvature where curved, wire radius per length."""
    d = np.diff(needle.centreline[:, :2], axis=0)
    ds = np.linalg.norm(d, axis=1)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    turn, w = np.diff(heading), (ds[1:] + ds[:-1]) / 2
    k = np.abs(turn) / w
    straight = k * ds.sum() < 0.3
    curved = k[~straight]
    return {"net": np.degrees(heading[-1] - heading[0]), "total": np.degrees(np.abs(turn).sum()),
            "straight": w[straight].sum() / w.sum(),
            "spread": curved.std() / curved.mean() if len(curved) else 0.0,
            "wire": needle.wire_radius / ds.sum()}


TOLERANCE = {"net": 20.0, "total": 20.0, "straight": 0.1, "spread": 0.2}


def differs(a: dict, b: dict) -> bool:
    return (any(abs(a[k] - b[k]) > tol for k, tol in TOLERANCE.items())
            or abs(np.log(a["wire"] / b["wire"])) > np.log(1.5))


@pytest.mark.parametrize("name", list(HELDOUT))
def test_heldout_needle_builds(name):
    n = make_needle(name)
    assert n.name == name and n.mesh_path and n.mesh_path.endswith(".obj")
    assert len(n.pieces) >= 10 and all(p.kind == "capsule" and p.length < 4.0 for p in n.pieces)
    assert 2.0 < max(n.footprint) < 25.0  # fits the needle region and the workspace
    np.testing.assert_allclose(n.centreline.mean(0), 0.0, atol=1e-9)
    np.testing.assert_array_equal(n.centreline, heldout_needle(name).centreline)


def test_documented_dimensions():
    turns = {name: shape(heldout_needle(name))["net"] for name in HELDOUT}
    assert turns["heldout-straight"] == pytest.approx(0.0, abs=1e-6)
    assert turns["heldout-arc300"] == pytest.approx(300.0, abs=10.0)
    assert turns["heldout-shallow"] == pytest.approx(90.0, abs=5.0)
    assert turns["heldout-compound"] == pytest.approx(200.0, abs=10.0)
    assert heldout_needle("heldout-hook").wire_radius == pytest.approx(0.8)
    assert heldout_needle("heldout-shallow").footprint == pytest.approx((20.8, 5.1), abs=0.1)


def test_heldout_needles_are_no_random_draw_and_no_named_needle():
    rng = np.random.default_rng(0)
    draws = [shape(sample_needle(rng)) for _ in range(300)]
    named = [shape(make_needle(n)) for n in ("standard", "irregular1", "irregular2")]
    for name in HELDOUT:
        mine = shape(heldout_needle(name))
        close = [s for s in draws + named if not differs(mine, s)]
        assert not close, (name, mine, close[:1])
    # the test can see a match: each named needle's family is among the random draws
    assert all(any(not differs(n, s) for s in draws) for n in named)


def test_family_transfer_protocol():
    spec = PROTOCOLS["family-transfer"]
    assert not spec.trains and spec.eval_episodes == 100
    assert spec.eval_tasks == TRANSFER_TASKS + tuple(HELDOUT_TASKS)
    assert len(HELDOUT_TASKS) == len(HELDOUT) >= 5
    assert set(HELDOUT_TASKS) <= set(TASKS)  # so test_env's check_env covers every one
    assert HELDOUT_TASKS["NeedlePick-Heldout-Straight-v0"] == "heldout-straight"


@pytest.mark.parametrize("task", list(HELDOUT_TASKS))
def test_scripted_demonstrator_grasps_heldout_needles(task):
    env = gym.make(task)
    agent = ScriptedAgent(env)
    wins = sum(run_episode(env, agent.act, seed=2000 + s)[2][-1]["is_success"] for s in range(10))
    env.close()
    assert wins >= 9


def test_family_transfer_results_of_a_checkpoint(tmp_path, monkeypatch):
    tiny = Protocol(id="test-heldout", note="test-sized", train_steps=20, eval_every=20, eval_episodes=1)
    quick = dataclasses.replace(PROTOCOLS["family-transfer"], eval_episodes=2)
    monkeypatch.setitem(PROTOCOLS, tiny.id, tiny)
    monkeypatch.setitem(PROTOCOLS, quick.id, quick)
    train("scripted", "NeedlePick-Standard-v0", tiny, 0, tmp_path)
    ckpt = next(tmp_path.glob("scripted-*/checkpoint"))
    data = json.loads(evaluate_checkpoint(ckpt, "family-transfer", tmp_path / "eval").read_text())
    assert [e["task"] for e in data["evaluations"]] == list(quick.eval_tasks)
    assert data["agent"]["supervision"] == "privileged" and results.problems(data) == []
