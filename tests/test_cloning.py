"""The cloners (``bc``, ``dagger``): runs through the protocol runner, DAgger's labels, resume,
``--set`` on the variant's own field, augmentation."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import killed_at

from needlebench.agents import from_checkpoint, make_agent, resolve
from needlebench.agents.cloning.data import Labelled, label_demonstrations
from needlebench.agents.cloning.nets import SpatialSoftmax, random_shift
from needlebench.agents.scripted import ScriptedAgent
from needlebench.protocols.runner import train
from needlebench.protocols.specs import PROTOCOLS, Protocol
from needlebench.seeds import training_seed
from needlebench.tasks.actions import IDLE, X_MINUS, X_PLUS, Y_MINUS, Y_PLUS
from needlebench.tasks.wrappers import VirtualClutch

TINY = Protocol(id="test-cloning", note="test-sized", train_steps=60, eval_every=20, eval_episodes=2,
                demo_steps=60)
TASK = "NeedlePick-Standard-v0"


@pytest.fixture(autouse=True)
def tiny_protocol(monkeypatch):
    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)


def _results(path):
    return json.loads(path.read_text())


@pytest.mark.parametrize("name, supervision", [("bc", "demos"), ("dagger", "expert")])
def test_cloners_run_through_the_runner_and_rebuild_from_their_checkpoint(tmp_path, name,
                                                                          supervision):
    data = _results(train(name, TASK, TINY, 0, tmp_path, preset="tiny", progress=False))
    assert [e["step"] for e in data["evaluations"]] == [20, 40, 60]
    assert data["agent"]["supervision"] == supervision
    checkpoint = tmp_path / f"{name}-{TASK}-{TINY.id}-s0" / "checkpoint"
    agent = from_checkpoint(checkpoint)
    assert agent.name == name and agent.cfg.dagger == (name == "dagger")
    assert agent.progress["updates"] == 4 + 3 * 3  # bc makes DAgger's round updates too
    record = json.loads((checkpoint / "run.json").read_text())  # as saved before the
    for key in ("encoder", "keypoints", "ema", "aux", "approach"):  # the fields added since
        del record["config"][key]
    (checkpoint / "run.json").write_text(json.dumps(record))
    assert from_checkpoint(checkpoint).cfg == agent.cfg


@pytest.mark.parametrize("approach", ["high", "low"])
def test_dagger_labels_are_the_demonstrators_at_the_states_it_visited(tmp_path, approach):
    """Re-simulate every DAgger episode from its seed and executed actions: each stored image
    is the state's, and each label is what the demonstrator (at ``approach``) does there."""
    agent = make_agent("dagger", preset="tiny", overrides={"approach": approach})
    steps = []
    agent.train(lambda: VirtualClutch(gym.make(TASK, obs_mode="dsa"), agent.h_clutch), 40,
                lambda t, s=None: steps.append(t), tmp_path, demo_steps=30)
    assert steps == list(range(1, 41))
    a = agent.data.arrays()
    starts = list(np.flatnonzero(a["first"])) + [len(agent.data)]
    n_demo = next(i for i, s in enumerate(starts) if s >= 30)  # DAgger's episodes follow
    env = VirtualClutch(gym.make(TASK, obs_mode="dsa"), agent.h_clutch)
    expert, checked = ScriptedAgent(env, approach=approach), 0
    for k, (begin, end) in enumerate(zip(starts[n_demo:-1], starts[n_demo + 1:])):
        obs, _ = env.reset(seed=training_seed(0, k))
        for i in range(begin, end):
            assert np.array_equal(obs, a["obs"][i])
            assert a["label"][i] == expert.act()
            checked += 1
            if i + 1 < end:
                executed = a["prev"][i + 1]
                obs, *_ = env.step(a["label"][i] if executed == IDLE else executed)
    env.close()
    assert checked == 40 and len(agent.data) - starts[n_demo] == 40


@pytest.mark.parametrize("name, overrides", [
    ("bc", None), ("dagger", None),
    ("dagger", {"encoder": "keypoints", "keypoints": "4", "ema": "0.9"}),  # both saved
    ("bc", {"encoder": "resnet", "frames": "2"}),
])
def test_a_cloner_killed_at_a_mark_and_resumed_gives_the_same_results(tmp_path, monkeypatch,
                                                                       name, overrides):
    whole = _results(train(name, TASK, TINY, 0, tmp_path / "whole", preset="tiny",
                           overrides=overrides, progress=False))["evaluations"]
    cls = type(make_agent(name, preset="tiny"))
    plain = cls.train

    monkeypatch.setattr(cls, "train", killed_at(plain, 41))  # just after the mark at 40
    with pytest.raises(SystemExit, match="checkpoint at step 40"):
        train(name, TASK, TINY, 0, tmp_path / "split", preset="tiny", overrides=overrides,
              progress=False)
    monkeypatch.setattr(cls, "train", plain)
    resumed = _results(train(name, TASK, TINY, 0, tmp_path / "split", preset="tiny",
                             overrides=overrides, progress=False))["evaluations"]
    assert resumed == whole


@pytest.mark.parametrize("name, key, text, value", [
    ("dagger", "dagger", "false", False),  # the variant's own field, set back
    ("bc", "dagger", "true", True),
    ("bc", "obs", "state", "state"),
    ("dagger", "beta", "0.25", 0.25),
    ("dagger", "approach", "low", "low"),
])
def test_set_applies_to_the_variant_and_is_recorded(name, key, text, value):
    run = resolve(name, preset="tiny", overrides={key: text})
    assert getattr(run.config, key) == value and run.overrides == {key: value}
    assert getattr(make_agent(name, preset="tiny", overrides={key: text}).cfg, key) == value


def test_the_state_cloner_is_privileged_and_a_variant_default_is_no_override():
    assert make_agent("bc", preset="tiny", overrides={"obs": "state"}).supervision == "privileged"
    assert resolve("dagger", preset="tiny", overrides={"dagger": "true"}).overrides == {}


def test_spatial_softmax_finds_a_bright_pixel_and_ema_acts_with_averaged_weights():
    maps = torch.full((1, 2, 32, 32), -50.0)
    maps[0, 0, 8, 24] = maps[0, 1, 31, 0] = 50.0
    x0, x1, y0, y1 = SpatialSoftmax()(maps)[0].tolist()
    lin = np.linspace(-1, 1, 32)
    assert np.allclose([x0, y0, x1, y1], [lin[24], lin[8], lin[0], lin[31]], atol=1e-4)
    agent = make_agent("bc", preset="tiny", overrides={"ema": "0.5"})
    env = gym.make(TASK, obs_mode="dsa")
    label_demonstrations(env, ScriptedAgent(env.unwrapped), agent.data, 30, 0)
    env.close()
    start = [p.clone() for p in agent.net.parameters()]
    agent.fit(3)
    assert not any(avg.requires_grad for avg in agent.acting.parameters())
    moved = [(avg - p0).abs().sum() < (p - p0).abs().sum() for avg, p, p0 in
             zip(agent.acting.parameters(), agent.net.parameters(), start) if not p.equal(p0)]
    assert moved and all(moved)  # the average lags the trained weights
    with pytest.raises(ValueError, match="ema must lie in"):
        make_agent("bc", preset="tiny", overrides={"ema": "1"})
    with pytest.raises(ValueError, match="encoder must be one of conv, keypoints, resnet, got 'vit'"):
        make_agent("bc", preset="tiny", overrides={"encoder": "vit"})


def test_the_offset_target_is_the_demonstrators_and_old_data_loads_without_it(tmp_path):
    """Each labelled step keeps the gripper–needle offset; where the demonstrator moves along
    x or y more than a step from its grasp point, it moves the offset's way."""
    env = gym.make("NeedlePick-Standard-v1", obs_mode="dsa")
    expert = ScriptedAgent(env.unwrapped)
    agent = make_agent("dagger", preset="tiny", overrides={"aux": "1"})
    assert agent.supervision == "state-target"
    label_demonstrations(env, expert, agent.data, 200, 0)
    env.close()
    a = agent.data.arrays()
    assert a["aux"].shape == (len(agent.data), 4) and np.isfinite(a["aux"]).all()
    moves = {X_PLUS: (0, 1), X_MINUS: (0, -1), Y_PLUS: (1, 1), Y_MINUS: (1, -1)}
    checked = 0
    for label, offset in zip(a["label"], a["aux"]):
        if label in moves and abs(offset[moves[label][0]]) > 1.5:
            axis, sign = moves[label]
            assert np.sign(offset[axis]) == sign
            checked += 1
    assert checked > 20
    before = agent.loss(agent.data.sample(64, 1, np.random.default_rng(0)))["aux"].item()
    agent.fit(30)
    after = agent.loss(agent.data.sample(64, 1, np.random.default_rng(0)))["aux"].item()
    assert after < before
    saved = {k: v for k, v in a.items() if k != "aux"}  # a file from before the target
    np.savez(tmp_path / "labelled.npz", **saved)
    old = Labelled.load(tmp_path / "labelled.npz")
    assert len(old) == len(agent.data) and np.isnan(old.arrays()["aux"]).all()
    agent.data = old
    assert agent.loss(old.sample(8, 1, np.random.default_rng(0)))["aux"].item() == 0
    with pytest.raises(ValueError, match="aux=1.0 needs obs='dsa'"):
        make_agent("bc", preset="tiny", overrides={"aux": "1", "obs": "state"})


def test_random_shift_crops_the_edge_padded_frames_at_one_offset_per_sample():
    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (5, 2, 8, 8, 3), dtype=np.uint8)
    assert random_shift(images, 0, rng) is images
    out = random_shift(images, 2, rng)
    padded = np.pad(images, ((0, 0), (0, 0), (2, 2), (2, 2), (0, 0)), mode="edge")
    for i in range(5):
        crops = [(dy, dx) for dy in range(5) for dx in range(5)
                 if np.array_equal(padded[i, :, dy:dy + 8, dx:dx + 8], out[i])]
        assert crops  # both frames of the sample share one offset


def test_render_draws_a_trained_agents_evaluation_episode(tmp_path):
    from PIL import Image

    from needlebench.render import render_checkpoint

    train("bc", TASK, TINY, 0, tmp_path, preset="tiny", progress=False)
    checkpoint = tmp_path / f"bc-{TASK}-{TINY.id}-s0" / "checkpoint"
    line = render_checkpoint(checkpoint, tmp_path / "bc.png", size=48)
    assert line.startswith(f"bc on {TASK} seed {TINY.eval_seeds(0)[0]}: ")
    image = Image.open(tmp_path / "bc.png")
    assert image.size == (4 * 48, 4 * 48)  # camera + three DSA channels; four key frames
