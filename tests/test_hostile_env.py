"""The environment under attack: bad actions, options, kwargs, meshes; misuse; memory."""

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from conftest import run_episode
from gymnasium.error import ResetNeeded

from needlebench.agents.scripted import ScriptedAgent
from needlebench.tasks import fsm
from needlebench.tasks.actions import TOGGLE, YAW_MINUS, Z_PLUS
from needlebench.tasks.needle_pick import NeedlePickEnv
from needlebench.tasks.needle_spec import MESH_LIMITS, make_needle
from needlebench.tasks.needles import named_needle, tube_mesh
from needlebench.tasks.wrappers import DSAObservation, VirtualClutch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# ---------------------------------------------------------------- actions


@pytest.mark.parametrize("action", [9, 10, -1, 1.5, np.float64(3.0), "a", None, True,
                                    np.bool_(True), np.array([3]), np.array([1, 2]),
                                    np.array(9), np.int64(-1)])
def test_step_refuses_what_the_action_space_does_not_contain(make_env, action):
    env = make_env()
    env.reset(seed=0)
    assert not env.action_space.contains(action) or isinstance(action, (bool, np.bool_))
    with pytest.raises(ValueError, match="invalid action"):
        env.unwrapped.step(action)


def test_the_clutch_idles_through_its_own_call_and_the_wrappers_below_it():
    env = VirtualClutch(DSAObservation(gym.make("NeedlePick-v0", obs_mode="rgbd",
                                                image_size=64)), h_clutch=2)
    env.reset(seed=0)
    base = env.unwrapped
    start = base.scene.tip.copy()
    obs, r, _, _, info = env.step(Z_PLUS)
    assert info["clutch_engaged"] and r == -0.001 and obs.shape == (64, 64, 3)
    np.testing.assert_array_equal(base.scene.tip, start)
    with pytest.raises(ValueError, match="invalid action"):
        env.step(9)  # the agent's action is checked while the clutch holds too
    env.step(Z_PLUS)  # the last clutch step
    _, _, _, _, info = env.step(Z_PLUS)
    assert not info["clutch_engaged"] and base.scene.tip[2] == pytest.approx(start[2] + 2.0)
    env.close()


# ---------------------------------------------------------------- episode order


def test_step_after_the_end_or_before_reset_raises(make_env):
    env = make_env()
    agent = ScriptedAgent(env)
    _, _, infos = run_episode(env, agent.act, seed=0)
    assert infos[-1]["is_success"]
    with pytest.raises(ResetNeeded, match="reset"):
        env.step(Z_PLUS)  # no second +1 for the same success
    short = make_env(horizon=2)
    short.reset(seed=0)
    short.step(TOGGLE)
    _, _, _, truncated, _ = short.step(TOGGLE)
    assert truncated
    with pytest.raises(ResetNeeded):
        short.step(TOGGLE)
    short.reset(seed=1)
    short.step(TOGGLE)  # a reset starts a new episode
    with pytest.raises(ResetNeeded):
        NeedlePickEnv().step(0)


def test_the_horizon_argument_is_the_only_time_limit(make_env):
    env = make_env("NeedlePick-Standard-v0", horizon=200)
    assert env.spec.max_episode_steps is None and env.unwrapped.horizon == 200
    env.reset(seed=0)
    for t in range(1, 201):
        _, r, terminated, truncated, info = env.step(YAW_MINUS + t % 2)  # yaw to and fro
        assert not terminated and truncated == (t == 200)
    assert r == fsm.OUTCOMES[fsm.FSMState.TIMEOUT].reward == -0.1
    assert info["fsm_state"] == fsm.FSMState.TIMEOUT


# ---------------------------------------------------------------- reset options and kwargs


@pytest.mark.parametrize("options, named", [
    ({"gripper_pose": (0, 0, -50, 0)}, r"gripper_pose=\(0, 0, -50, 0\)"),
    ({"gripper_pose": (25.0, 0, 10, 0)}, r"gripper_pose=\(25.0, 0, 10, 0\)"),
    ({"gripper_pose": (0, 0, 10, 1e9)}, "1e\\+09"),
    ({"needle_pose": (1e9, 0, 0)}, r"needle_pose=\(1000000000.0, 0, 0\)"),
    ({"needle_pose": (0, -95, 0)}, r"needle_pose=\(0, -95, 0\).*off the plane"),
    ({"needle_pose": ("a", "b", "c")}, "'a'"),
    ({"needle_pose": None}, "None"),
    ("x", "'x'"),
    ([("needle_pose", (0, 0, 0))], "needle_pose"),
])
def test_bad_reset_options_name_the_value(make_env, options, named):
    env = make_env()
    with pytest.raises(ValueError, match=named):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize("kwargs, named", [
    ({"depth_noise": True}, "True"),
    ({"depth_noise": float("nan")}, "nan"),
    ({"depth_noise": float("inf")}, "inf"),
    ({"depth_noise": -0.5}, "-0.5"),
    ({"horizon": True}, "True"),
    ({"zoom_margin": True}, "True"),
    ({"image_size": 64.0}, "64.0"),
])
def test_bad_kwargs_are_refused(kwargs, named):
    with pytest.raises(ValueError, match=named):
        NeedlePickEnv(**kwargs)


# ---------------------------------------------------------------- user meshes


def test_a_png_named_stl_is_refused_clearly(tmp_path, monkeypatch):
    from PIL import Image

    path = tmp_path / "needle.stl"
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (64, 64, 3), np.uint8)).save(
        path, format="PNG")
    # Without charset_normalizer (as in a bare install) trimesh's STL reader fails on import.
    monkeypatch.setitem(sys.modules, "charset_normalizer", None)
    with pytest.raises(ValueError, match="needle.stl") as err:
        make_needle(str(path))
    assert ".stl" in str(err.value) and "charset" not in str(err.value)
    assert "module" not in str(err.value)


def test_a_huge_mesh_file_is_refused_before_reading(tmp_path):
    path = tmp_path / "huge.obj"
    with open(path, "wb") as f:  # sparse: takes no disk space
        f.truncate(MESH_LIMITS["file_bytes"] + 1)
    with pytest.raises(ValueError, match="MiB"):
        make_needle(str(path))


def test_a_large_fine_needle_loads_in_bounded_memory(tmp_path):
    """40 × 27 mm with a 0.4 mm wire: once a 6 GiB voxel-distance matrix, now linear."""
    from needlebench.tasks.needles import _arc, _centred, _fit_box

    path = tmp_path / "fine.obj"
    xy = _fit_box(_arc(1.0, 219.0), (39.6, 26.6))
    tube_mesh(_centred(xy), 0.2).export(path)
    needle = make_needle(str(path))
    assert needle.wire_radius == pytest.approx(0.2)
    assert needle.footprint[0] == pytest.approx(40.0, abs=0.5)


def test_meshes_past_the_work_limits_are_refused(tmp_path, monkeypatch):
    path = tmp_path / "needle.obj"
    tube_mesh(named_needle("standard").centreline, 0.5).export(path)
    for key, match in (("triangles", "triangles"), ("surface_samples", "surface samples"),
                       ("voxels", "voxels")):
        monkeypatch.setitem(MESH_LIMITS, key, 10)
        with pytest.raises(ValueError, match=match):
            make_needle(str(path))
        monkeypatch.undo()
    assert make_needle(str(path)).wire_radius == pytest.approx(0.5)


# ---------------------------------------------------------------- memory


def _growth_mb(task, resets, warmup):
    out = subprocess.run(
        [sys.executable, os.path.join(ROOT, "benchmarks", "env_memory.py"), "--task", task,
         "--resets", str(resets), "--warmup", str(warmup)],
        capture_output=True, text=True, check=True).stdout.split()
    return float(out[2]) - float(out[1])


@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="reads Linux RSS")
@pytest.mark.parametrize("task, resets", [("NeedlePick-Standard-v0", 500),
                                          ("NeedlePick-Random-v0", 200)])
def test_memory_does_not_grow_with_resets(task, resets):
    # Before: 6.9 (Standard) and 50 (Random) MiB per 1000 resets; the bound is 1 per 1000
    # plus 0.5 MiB of measurement slack.
    assert _growth_mb(task, resets, warmup=50) <= resets / 1000 + 0.5
