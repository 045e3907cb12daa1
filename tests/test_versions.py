"""Task versions: every -v0 id has a -v1 that differs in what the camera sees only."""

from __future__ import annotations

import hashlib

import gymnasium as gym
import numpy as np
import pytest

import needlebench  # noqa: F401
from needlebench.agents.scripted import ScriptedAgent
from needlebench.protocols.specs import PROTOCOLS
from needlebench.tasks import dsa
from needlebench.tasks.camera import GRIPPER
from needlebench.tasks.needle_pick import NeedlePickEnv
from needlebench.tasks.registry import TASKS, version_of, versioned
from needlebench.tasks.versions import V0, V1


def test_every_v0_id_has_a_v1_with_the_same_task():
    v0 = [t for t in TASKS if t.endswith("-v0")]
    assert len(v0) == len(TASKS) / 2
    for task in v0:
        assert TASKS[versioned(task, 1)] == {**TASKS[task], "version": 1}
        assert "version" not in TASKS[task]  # the v0 ids' kwargs are as they always were
        assert version_of(versioned(task, 1)) == 1
    assert versioned("NeedlePick-Heldout-Hook-v0", 1) == "NeedlePick-Heldout-Hook-v1"
    with pytest.raises(ValueError, match="'NeedlePick'"):
        version_of("NeedlePick")
    with pytest.raises(ValueError, match="unknown task version 2"):
        NeedlePickEnv(version=2)


def test_v1_changes_observations_only():
    """Same seed, same actions: the same states, rewards and flags in v0 and v1 (physics,
    actions, FSM and the starting state do not depend on the version)."""
    runs = []
    for version in (0, 1):
        env = gym.make(f"NeedlePick-Irregular2-v{version}")
        agent, out = ScriptedAgent(env.unwrapped), []
        for seed in (0, 1):
            obs, _ = env.reset(seed=seed)
            done = False
            while not done:
                obs, r, term, trunc, info = env.step(agent.act())
                out.append((obs.tobytes(), r, term, trunc, info["is_success"]))
                done = term or trunc
        assert out[-1][4]  # the demonstrator succeeds
        runs.append(out)
        env.close()
    assert runs[0] == runs[1]


def _v0_digest() -> str:
    h = hashlib.sha256()
    for kwargs in ({}, {"dsa_renderer": "exact"}, {"mask_source": "sim"}):
        env = gym.make("NeedlePick-Standard-Noise10-v0", obs_mode="dsa", **kwargs)
        for seed in (0, 1):
            obs, _ = env.reset(seed=seed)
            for a in (0, 2, 4, 4, 8, 5):
                obs, *_ = env.step(a)
                h.update(obs.tobytes())
        env.close()
    return h.hexdigest()


def test_v0_observations_are_unchanged():
    """v0's DSA images, bit for bit as before v1 existed (results and checkpoints made on v0
    stay replayable). Computed at 450b064 with pybullet 3.2.7's TinyRenderer."""
    assert _v0_digest() == "4cb8a7157f270de80d1415f4f7ee8f7c05040a9135ef450c6caa77d496345a21"


def _gripper_at_reset(version: int, seeds=range(5)):
    """Per reset: the gripper's pixels in DSA channel 0's full view (fast path, 64 × 64), its
    mean channel-0 value and the needle's."""
    env = NeedlePickEnv(obs_mode="dsa", version=version)
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        env.scene.show_plane(False)
        d_needle, d_gripper, needle = env.spotlight._view(lambda d: d, dsa.OUT)
        env.scene.show_plane(True)
        gripper = dsa.color_masks(env.camera.render(False, size=dsa.OUT).rgb)[1]
        out.append((int(gripper.sum()), d_gripper[gripper].mean(), d_needle[needle].mean()))
    env.close()
    return np.array(out)


def test_v1_gripper_is_a_bright_blob_at_reset():
    v0, v1 = _gripper_at_reset(0), _gripper_at_reset(1)
    assert v1[:, 0].mean() >= 120 and v1[:, 0].min() >= 80
    assert v1[:, 1].mean() > v1[:, 2].mean()  # brighter than the needle
    assert v0[:, 1].mean() < v0[:, 2].mean()  # v0: near = dark
    assert v1[:, 0].mean() > 1.5 * v0[:, 0].mean()


@pytest.mark.parametrize("source", ["color", "sim"])
def test_v1_shaft_is_drawn_but_outside_the_gripper_masks(source):
    """Straight above the tip, in the shaft's place, v1 draws grey that no mask takes; v0
    draws the shaft in the gripper's colour and body."""
    counts = {}
    for version in (0, 1):
        env = NeedlePickEnv(obs_mode="rgbd", image_size=200, version=version)
        obs, _ = env.reset(seed=0, options={"gripper_pose": (0, -20, 0, 0),
                                            "needle_pose": (0, -60, 0)})
        top = 10 + env.scene.look.wrist_mm[2]  # the tip (at 0) + jaw to the hinge + wrist
        shaft = env.camera.project(np.array([[0, -20, top + 3]]))[0]
        assert np.all((shaft > 0) & (shaft < 1))
        r, c = (np.array([shaft[1], shaft[0]]) * 200).astype(int)
        gripper = dsa.masks(obs["rgb"], obs["segmentation"], source)[1]
        counts[version] = (bool(gripper[r, c]), obs["rgb"][r, c].tolist(),
                           int(obs["segmentation"][r, c]))
        env.close()
    assert counts[0][0] and counts[0][2] == GRIPPER
    assert not counts[1][0] and counts[1][2] != GRIPPER
    grey = counts[1][1]
    assert max(grey) - min(grey) < 10 and max(grey) > 40  # drawn, grey


def test_v1_depth_is_near_bright_at_4_25_levels_per_mm():
    assert V1.camera.near_bright and not V0.camera.near_bright
    assert V1.camera.levels_per_mm >= 4.25
    far, near = V1.camera.depth_range_mm[1], V1.camera.depth_range_mm[0]
    codes = V1.camera.depth_to_uint8(np.array([near - 5, near, (near + far) / 2, far, far + 5]))
    assert codes.tolist() == [255, 255, 128, 0, 0]
    env = NeedlePickEnv(obs_mode="rgbd", image_size=200, version=1)
    obs, _ = env.reset(seed=0, options={"gripper_pose": (0, 0, 15, 0), "needle_pose": (0, -10, 0)})
    seg, depth = obs["segmentation"], obs["depth"][..., 0]
    assert np.median(depth[seg == GRIPPER]) > np.median(depth[seg == 2]) > 0  # gripper nearer
    env.close()


def test_evaluation_protocols_follow_the_training_tasks_version():
    spec = PROTOCOLS["family-transfer"]
    assert spec.tasks_for("NeedlePick-Random-v1") == tuple(versioned(t, 1) for t in spec.eval_tasks)
    assert spec.tasks_for("NeedlePick-Standard-v0") == spec.eval_tasks
