import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import run_episode

import needlebench
from needlebench.agents.scripted import ScriptedAgent
from needlebench.tasks import fsm
from needlebench.tasks.actions import (
    ACTION_NAMES,
    STATE_FIELDS,
    TOGGLE,
    WORKSPACE_MM,
    X_MINUS,
    X_PLUS,
    YAW_MINUS,
    Z_MINUS,
    Z_PLUS,
)
from needlebench.tasks.camera import GRIPPER, NEEDLE, PLANE
from needlebench.tasks.needle_pick import NeedlePickEnv
from needlebench.tasks.registry import TASKS


def test_registration_styles():
    assert gym.register_envs(needlebench) is None
    for task_id in TASKS:
        assert gym.spec(task_id).max_episode_steps is None  # the env's own horizon truncates
    env = gym.make("needlebench:NeedlePick-v0")
    assert env.unwrapped.spec.id == "NeedlePick-v0"
    env.close()
    names = set(TASKS)
    for needle in ("Standard", "Small", "Large", "Irregular1", "Irregular2"):
        assert {f"NeedlePick-{needle}-v0", f"NeedlePick-{needle}-Noise10-v0",
                f"NeedlePick-{needle}-Noise50-v0"} <= names
    assert {"NeedlePick-v0", "NeedlePick-Random-v0"} <= names


def test_spaces(make_env):
    env = make_env("NeedlePick-Large-v0")
    assert env.action_space == gym.spaces.Discrete(9)
    obs, info = env.reset(seed=0)
    assert obs.shape == (len(STATE_FIELDS),) and obs.dtype == np.float32
    assert set(info) >= {"fsm_state", "is_success"}
    env = make_env("NeedlePick-v0", obs_mode="rgbd", image_size=48)
    obs, _ = env.reset(seed=0)
    assert obs["rgb"].shape == (48, 48, 3) and obs["rgb"].dtype == np.uint8
    assert obs["depth"].shape == (48, 48, 1) and obs["depth"].dtype == np.uint8
    assert obs["depth_mm"].dtype == np.float32 and obs["segmentation"].shape == (48, 48)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("task_id", list(TASKS))
def test_check_env_every_task(task_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(task_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=False)
    env.close()


def test_check_env_rgbd_and_render():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = NeedlePickEnv(obs_mode="rgbd", image_size=32, render_mode="rgb_array")
    check_env(env)
    sb3_check_env(env, warn=False)
    env.reset(seed=0)
    assert env.render().shape == (32, 32, 3)
    env.close()


def _trace(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs.copy()]
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out += [obs.copy(), r, int(info["fsm_state"])]
        if te or tr:
            break
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_same_seed_same_episode_and_envs_do_not_interfere(make_env):
    actions = np.random.default_rng(3).integers(0, 9, 100)
    e1, e2 = make_env(), make_env()
    first = _trace(e1, 7, actions)
    # Interleave a second env in between, and reuse the first after other episodes.
    _trace(e2, 8, actions[::-1])
    _trace(e1, 9, actions)
    _same(first, _trace(e1, 7, actions))
    _same(first, _trace(e2, 7, actions))
    assert not np.array_equal(first[0], _trace(e1, 8, actions)[0])


@pytest.mark.parametrize("task", ["NeedlePick-v0", "NeedlePick-Random-v0"])
def test_an_episode_depends_on_its_seed_alone(make_env, task):
    # Grasps and pushes before leave Bullet caches that used to carry over (NeedlePick-v0's
    # seed 2 differed after seeds 0 and 1); every reset now builds a fresh world.
    used = make_env(task)
    agent = ScriptedAgent(used)
    for seed in (0, 1):
        run_episode(used, agent.act, seed=seed)
    fresh = make_env(task)
    _same(run_episode(used, agent.act, seed=2)[0],
          run_episode(fresh, ScriptedAgent(fresh).act, seed=2)[0])


def test_scripted_episode_is_deterministic(make_env):
    env = make_env("NeedlePick-Irregular2-v0")
    agent = ScriptedAgent(env)
    a = run_episode(env, lambda o: agent.act(o), seed=11)
    b = run_episode(env, lambda o: agent.act(o), seed=11)
    _same(a[0], b[0])
    assert a[1] == b[1] and [i["fsm_state"] for i in a[2]] == [i["fsm_state"] for i in b[2]]


_CHILD = """
import hashlib, numpy as np, gymnasium as gym, needlebench
from needlebench.agents.scripted import ScriptedAgent
env = gym.make("NeedlePick-Random-v0"); agent = ScriptedAgent(env); h = hashlib.sha256()
for seed in (0, 1):
    obs, _ = env.reset(seed=seed); h.update(obs.tobytes())
    for _ in range(40):
        obs, r, te, tr, info = env.step(agent.act())
        h.update(obs.tobytes()); h.update(np.float64(r).tobytes()); h.update(bytes([info["fsm_state"]]))
        if te or tr: break
print(h.hexdigest())
"""


def test_determinism_across_processes():
    digests = {
        subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True,
                       check=True).stdout.strip()
        for _ in range(2)
    }
    assert len(digests) == 1 and len(digests.pop()) == 64


# ---------------------------------------------------------------- FSM


def test_fsm_table_priorities():
    t = fsm.transition
    assert t(True, 6.0, False, 5) == fsm.OUTCOMES[fsm.FSMState.SUCCESS]
    assert t(True, 6.0, True, 100).state == fsm.FSMState.SUCCESS
    assert t(True, 5.9, False, 5).state == fsm.FSMState.IN_PROGRESS
    assert t(False, 9.0, False, 5).state == fsm.FSMState.IN_PROGRESS  # lifted but not grasped
    assert t(False, 0.0, True, 100) == fsm.OUTCOMES[fsm.FSMState.TIMEOUT]
    assert t(False, 0.0, True, 50) == fsm.OUTCOMES[fsm.FSMState.OUT_OF_WORKSPACE]
    rewards = {s: o.reward for s, o in fsm.OUTCOMES.items()}
    assert rewards == {fsm.FSMState.SUCCESS: 1.0, fsm.FSMState.TIMEOUT: -0.1,
                       fsm.FSMState.OUT_OF_WORKSPACE: -0.01, fsm.FSMState.IN_PROGRESS: -0.001}


def test_success_terminates_with_reward_one(make_env):
    env = make_env()
    agent = ScriptedAgent(env)
    _, rewards, infos = run_episode(env, lambda o: agent.act(o), seed=0)
    assert rewards[-1] == 1.0 and infos[-1]["is_success"] and infos[-1]["lift_mm"] >= 6.0
    assert infos[-1]["fsm_state"] == fsm.FSMState.SUCCESS
    assert all(r == -0.001 for r in rewards[:-1])
    assert not any(i["is_success"] for i in infos[:-1])


def test_timeout_truncates_at_step_100(make_env):
    env = make_env()
    env.reset(seed=0)
    for t in range(1, 101):
        _, r, te, tr, info = env.step(YAW_MINUS + t % 2)  # rotate to and fro: never succeeds
        assert not te and tr == (t == 100)
    assert r == -0.1 and info["fsm_state"] == fsm.FSMState.TIMEOUT and not info["is_success"]


def test_workspace_guard_replaces_move_with_idle(make_env):
    env = make_env()
    x_max = WORKSPACE_MM[0, 1]
    env.reset(seed=0, options={"gripper_pose": (x_max - 1.0, 0.0, 10.0, 0.0)})
    scene = env.unwrapped.scene
    _, r, te, tr, info = env.step(X_PLUS)  # would reach x_max + 1
    assert info["out_of_workspace"] and r == -0.01 and not (te or tr)
    assert info["fsm_state"] == fsm.FSMState.OUT_OF_WORKSPACE
    np.testing.assert_allclose(scene.tip, (x_max - 1.0, 0.0, 10.0))
    _, r, _, _, info = env.step(X_MINUS)  # moving back is fine
    assert not info["out_of_workspace"] and r == -0.001
    env.reset(seed=0, options={"gripper_pose": (0.0, 0.0, 0.5, 0.0)})
    _, r, _, _, info = env.step(Z_MINUS)  # below the plane
    assert info["out_of_workspace"] and scene.tip[2] == pytest.approx(0.5)


# ---------------------------------------------------------------- grasping


def _descend_and_close(env, pose, needle_pose=(0.0, 0.0, 0.0)):
    env.reset(seed=0, options={"gripper_pose": pose, "needle_pose": needle_pose})
    scene = env.unwrapped.scene
    while scene.tip[2] >= 2.0:
        env.step(Z_MINUS)
    _, _, _, _, info = env.step(TOGGLE)
    return scene, info


def _apex_pose(env, du=0.0):
    """Gripper above the standard needle's apex, jaws across the wire, shifted ``du`` mm."""
    env.reset(seed=0, options={"needle_pose": (0.0, 0.0, 0.0)})
    points, _ = env.unwrapped.scene.needle_world()
    apex = points[np.argmax(points[:, 1])]
    # The wire runs along x at the apex; yaw 90° opens the jaws along y.
    return (apex[0], apex[1] + du, 10.2, np.pi / 2)


def test_grasp_lift_and_release(make_env):
    env = make_env()
    scene, info = _descend_and_close(env, _apex_pose(env))
    assert scene.grasped and info["grasped"]
    for _ in range(4):  # 6 mm take three or four 2 mm steps, by where the jaws caught it
        _, r, te, _, info = env.step(Z_PLUS)
        if te:
            break
    assert te and r == 1.0 and info["lift_mm"] >= 6.0
    env = make_env()
    scene, _ = _descend_and_close(env, _apex_pose(env))
    env.step(Z_PLUS)
    env.step(Z_PLUS)
    _, _, _, _, info = env.step(TOGGLE)  # open: release
    assert not scene.grasped and not info["grasped"]
    for _ in range(15):
        _, _, _, _, info = env.step(TOGGLE)  # toggling never re-grasps a needle in the air
        env.step(TOGGLE)
    assert info["lift_mm"] < 0.5  # it fell back onto the plane


def test_closing_on_air_or_plane_or_beside_the_needle_grasps_nothing(make_env):
    env = make_env()
    env.reset(seed=0, options={"gripper_pose": (0.0, 0.0, 10.0, 0.0),
                               "needle_pose": (0.0, 0.0, 0.0)})
    _, _, _, _, info = env.step(TOGGLE)
    assert not info["grasped"]
    scene, info = _descend_and_close(env, (15.0, 20.0, 10.2, 0.0))  # onto the plane
    assert not scene.grasped
    scene, info = _descend_and_close(env, _apex_pose(env, du=5.0))  # wire outside one jaw
    assert not scene.grasped


# ---------------------------------------------------------------- depth noise


def _depths(env, seed):
    obs, _ = env.reset(seed=seed)
    return obs["depth"][..., 0].astype(float), env.unwrapped.state_vector()


@pytest.mark.parametrize("eta", [0.1, 0.5])
def test_depth_noise_statistics_and_seeding(eta):
    clean_env = NeedlePickEnv(obs_mode="rgbd", image_size=128)
    noisy_env = NeedlePickEnv(obs_mode="rgbd", image_size=128, depth_noise=eta)
    clean, s_clean = _depths(clean_env, 5)
    noisy, s_noisy = _depths(noisy_env, 5)
    np.testing.assert_array_equal(s_clean, s_noisy)  # same initial state at any noise level
    mid = (clean > 100) & (clean < 155)
    diff = (noisy - clean)[mid]
    if eta == 0.1:  # little clipping: the noise is N(0, (255 η)^2)
        assert abs(diff.mean()) < 4 * 25.5 / np.sqrt(diff.size)  # 4 standard errors
        assert diff.std() == pytest.approx(25.5, rel=0.05)
    else:  # σ = 127.5 saturates often: clipped, but much wider than η = 0.1
        assert diff.std() > 60 and set(np.unique(noisy)) >= {0, 255}
    again, _ = _depths(noisy_env, 5)
    np.testing.assert_array_equal(noisy, again)
    other, _ = _depths(noisy_env, 6)
    assert not np.array_equal(noisy, other)
    clean_env.close()
    noisy_env.close()


def test_segmentation_labels_and_depth(make_env):
    env = make_env(obs_mode="rgbd", image_size=200)
    obs, _ = env.reset(seed=0, options={"gripper_pose": (0, 10, 10, 0), "needle_pose": (0, -10, 0)})
    seg, rgb, depth = obs["segmentation"], obs["rgb"].astype(int), obs["depth_mm"]
    for label, channel in ((PLANE, 0), (NEEDLE, 1), (GRIPPER, 2)):
        mask = seg == label
        assert mask.sum() > 20
        assert (rgb[mask].argmax(axis=1) == channel).mean() > 0.95  # synthetic colours
    # The gripper stands above the plane: it is nearer to the camera than the plane behind it.
    assert np.median(depth[seg == GRIPPER]) < np.median(depth[seg == PLANE])
    assert 70 < np.median(depth[seg == NEEDLE]) < 170


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize("kwargs, bad", [
    ({"obs_mode": "pixels"}, "'pixels'"),
    ({"needle": "bogus"}, "'bogus'"),
    ({"depth_noise": -0.1}, "-0.1"),
    ({"depth_noise": "high"}, "'high'"),
    ({"image_size": 5}, "5"),
    ({"render_mode": "human"}, "'human'"),
    ({"horizon": 0}, "0"),
])
def test_bad_kwargs_name_the_value(kwargs, bad):
    with pytest.raises(ValueError, match=bad.replace("(", r"\(")):
        NeedlePickEnv(**kwargs)


def test_numpy_actions_are_accepted(make_env):
    env = make_env()
    y = []
    for a in (np.int64(3), np.array(3), np.uint8(3), 3):  # y+ (2 mm) each time
        env.reset(seed=0)
        y0 = env.unwrapped.scene.tip[1]
        env.step(a)
        y.append(env.unwrapped.scene.tip[1] - y0)
    assert ACTION_NAMES[3] == "y+"
    np.testing.assert_allclose(y, 2.0)


def test_bad_reset_options(make_env):
    env = make_env()
    with pytest.raises(ValueError, match="gripper_pose"):
        env.reset(seed=0, options={"gripper_pose": (1, 2)})
    with pytest.raises(ValueError, match="teleport"):
        env.reset(seed=0, options={"teleport": True})


def test_user_mesh_task(tmp_path):
    from needlebench.tasks.needles import named_needle, tube_mesh

    path = tmp_path / "needle.obj"
    tube_mesh(named_needle("standard").centreline, 0.5).export(path)
    env = gym.make("NeedlePick-v0", needle=str(path))
    agent = ScriptedAgent(env)
    wins = sum(run_episode(env, lambda o: agent.act(o), seed=s)[2][-1]["is_success"]
               for s in range(10))
    assert wins >= 7
    env.close()


def test_the_pure_modules_start_no_pybullet():
    """Replays, agents and the action constants import without the simulator."""
    code = ("import sys, needlebench.agents, needlebench.agents.replay, needlebench.tasks.actions,"
            " needlebench.agents.scripted, needlebench.agents.cloning.agent,"
            " needlebench.agents.dreamer.agent; import needlebench.agents;"
            " print('pybullet' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False)
    assert proc.stdout.strip() == "False", proc.stderr
