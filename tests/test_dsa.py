import gymnasium as gym
import numpy as np
import pytest

from needlebench.agents.scripted import ScriptedAgent
from needlebench.tasks import dsa
from needlebench.tasks.actions import TOGGLE, X_MINUS, X_PLUS, Z_MINUS, Z_PLUS
from needlebench.tasks.fsm import FSMState
from needlebench.tasks.needle_pick import NeedlePickEnv
from needlebench.tasks.wrappers import DSAObservation, MixedObservation, VirtualClutch


def _exact_from_scene(env, noise=lambda d: d):
    """The paper-exact DSA of the env's current state (600 × 600 frame)."""
    frame = env.camera.render()
    return dsa.dsa_exact(frame.rgb, noise(env.camera.depth_uint8(frame.depth_mm)), frame.segmentation,
                         env.scene.jaw_closed, int(env._fsm_state))


def _iou(a, b):
    union = (a | b).sum()
    return 1.0 if union == 0 else (a & b).sum() / union


@pytest.mark.parametrize("renderer", ["fast", "exact"])
def test_dsa_space(renderer):
    env = NeedlePickEnv(obs_mode="dsa", dsa_renderer=renderer, image_size=200)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    assert env.observation_space.contains(obs)
    env.close()


@pytest.mark.parametrize("renderer", ["fast", "exact"])
def test_mixed_space_and_channels(renderer):
    env = NeedlePickEnv(obs_mode="mixed", dsa_renderer=renderer, image_size=128)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    img = obs["image"].astype(int)
    assert img.shape == (64, 64, 3)
    # Channel 0 = (R + B) / 2: on the red plane it is about half the red intensity; channel 1 is
    # the blue channel, which is zero on the red plane.
    plane = img[..., 1] == 0
    assert plane.mean() > 0.5 and abs(np.median(img[..., 0][plane]) - 255 / 2) < 40
    assert obs["gripper_state"] == 0 and obs["fsm_state"] == 0
    env.close()


@pytest.mark.parametrize("version", [0, 1])
def test_color_masks_match_simulator_segmentation(version):
    env = NeedlePickEnv(obs_mode="rgbd", version=version)
    ious = []
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        needle, gripper = dsa.color_masks(obs["rgb"])
        sim_needle, sim_gripper = dsa.masks(obs["rgb"], obs["segmentation"], "sim")
        ious += [_iou(needle, sim_needle), _iou(gripper, sim_gripper)]
    assert min(ious) > 0.9
    env.close()


def test_box_sits_on_the_needle_of_a_constructed_scene():
    env = NeedlePickEnv(obs_mode="dsa")
    # Gripper far from the needle, needle at a known place: project its wire with the camera.
    env.reset(seed=0, options={"needle_pose": (5.0, -10.0, 0.3), "gripper_pose": (-15, 25, 25, 0)})
    obs = env._observe()
    points, _ = env.scene.needle_world()
    u, v = env.camera.project(points).T
    box = env.spotlight._needle_box(dsa.color_masks(env.camera.render(size=64).rgb)[0])
    assert box is not None
    centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
    np.testing.assert_allclose(centre, [(u.min() + u.max()) / 2, (v.min() + v.max()) / 2], atol=0.01)
    side = max(np.ptp(u), np.ptp(v)) * 1.3
    assert box[2] - box[0] == pytest.approx(side, rel=0.15)
    # Channel 1 shows the needle filling the box; channel 2 is empty (gripper far away);
    # channel 0 shows the gripper and the box filled with 255 (the paper's B), nothing else.
    assert (obs[..., 1] > 0).mean() > 0.05 and not obs[..., 2].any()
    c0, r0 = int(np.ceil(box[0] * 64)), int(np.ceil(box[1] * 64))
    c1, r1 = int(box[2] * 64), int(box[3] * 64)
    assert np.all(obs[max(r0, 2):r1, c0:c1, 0] == 255)
    assert (obs[2:, :, 0] == 255).sum() <= (r1 - r0 + 2) * (c1 - c0 + 2)
    # Needle depth: the needle lies at ≈ 100-140 mm from the camera, uint8 over 70-170 mm.
    assert 60 < np.median(obs[..., 1][obs[..., 1] > 0]) < 190
    env.close()


@pytest.mark.parametrize("version", [0, 1])
def test_fast_and_exact_agree_over_50_states(version):
    env = NeedlePickEnv(obs_mode="dsa", version=version)
    agent = ScriptedAgent(env)
    ious, mad = [[], [], []], []
    for seed in range(50):
        env.reset(seed=seed)
        for _ in range(seed % 25):  # states from the start to the grasp and lift
            _, _, terminated, _, _ = env.step(agent.act())
            if terminated:
                break
        exact = _exact_from_scene(env)
        fast = env._observe()
        for c in range(3):
            ious[c].append(_iou(exact[..., c] > 0, fast[..., c] > 0))
        mad.append(np.abs(exact.astype(int) - fast.astype(int)).mean())
    per_channel = [float(np.mean(i)) for i in ious]
    print("per-channel IoU", per_channel, "MAD", np.mean(mad))
    assert np.mean(per_channel) >= 0.85
    assert min(per_channel) >= 0.75
    assert np.mean(mad) < 3.0  # of 255
    env.close()


@pytest.mark.parametrize("renderer", ["fast", "exact"])
def test_scalar_rows(renderer):
    env = NeedlePickEnv(obs_mode="dsa", dsa_renderer=renderer, image_size=200)
    env.reset(seed=0, options={"gripper_pose": (19.0, 0.0, 10.0, 0.0)})
    obs, *_ = env.step(TOGGLE)  # close the jaw
    assert np.all(obs[0, :, 0] == 255) and np.all(obs[1, :, 0] == 0)
    obs, *_, info = env.step(X_PLUS)  # leaves the workspace
    assert info["fsm_state"] == FSMState.OUT_OF_WORKSPACE
    assert np.all(obs[1, :, 0] == 85) and np.all(obs[0, :, 0] == 255)
    obs, *_ = env.step(TOGGLE)
    assert np.all(obs[0, :, 0] == 0)
    env.close()


@pytest.mark.parametrize("renderer", ["fast", "exact"])
def test_empty_needle_mask(renderer):
    env = NeedlePickEnv(obs_mode="dsa", dsa_renderer=renderer, image_size=200)
    # The needle far outside the camera's view: no box, zoom channels empty, gripper in ch 0.
    obs, _ = env.reset(seed=0, options={"needle_pose": (90.0, 90.0, 0.0)})
    assert not obs[..., 1].any() and not obs[..., 2].any()
    assert (obs[2:, :, 0] > 0).sum() > 10  # the gripper
    assert not (obs[2:, :, 0] == 255).any()  # no box
    env.close()


def test_dsa_wrapper_matches_obs_mode_exact():
    wrapped = DSAObservation(NeedlePickEnv(obs_mode="rgbd", image_size=200))
    direct = NeedlePickEnv(obs_mode="dsa", dsa_renderer="exact", image_size=200)
    a, _ = wrapped.reset(seed=3)
    b, _ = direct.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    for action in (4, 4, 8):
        a, *_ = wrapped.step(action)
        b, *_ = direct.step(action)
    np.testing.assert_array_equal(a, b)
    mixed = MixedObservation(NeedlePickEnv(obs_mode="rgbd", image_size=128))
    assert mixed.observation_space.contains(mixed.reset(seed=0)[0])
    with pytest.raises(ValueError, match="rgbd"):
        DSAObservation(NeedlePickEnv(obs_mode="state"))


@pytest.mark.parametrize("renderer", ["fast", "exact"])
def test_dsa_uses_noisy_depth_reproducibly(renderer):
    def obs_for(seed, eta):
        env = NeedlePickEnv(obs_mode="dsa", dsa_renderer=renderer, image_size=200,
                            depth_noise=eta)
        env.reset(seed=seed)
        obs, *_ = env.step(Z_MINUS)
        env.close()
        return obs

    clean, noisy = obs_for(1, 0.0), obs_for(1, 0.1)
    assert not np.array_equal(clean, noisy)
    np.testing.assert_array_equal(noisy, obs_for(1, 0.1))
    assert not np.array_equal(noisy, obs_for(2, 0.1))
    # Noise lives only on masked pixels: outside the masks both are zero.
    zoom = clean[..., 1:] == 0
    assert (noisy[..., 1:][zoom] == 0).mean() > 0.95


def test_registered_noise_task_gives_noisy_dsa():
    env = gym.make("NeedlePick-Standard-Noise50-v0", obs_mode="dsa")
    clean = gym.make("NeedlePick-Standard-v0", obs_mode="dsa")
    a, _ = env.reset(seed=0)
    b, _ = clean.reset(seed=0)
    assert np.abs(a.astype(int) - b.astype(int))[..., 1].mean() > 1.0
    env.close()
    clean.close()


@pytest.mark.parametrize("kwargs", [
    {"obs_mode": "dsa"}, {"obs_mode": "dsa", "dsa_renderer": "exact", "image_size": 96},
    {"obs_mode": "dsa", "mask_source": "sim"}, {"obs_mode": "mixed"},
    {"obs_mode": "mixed", "dsa_renderer": "exact", "image_size": 96},
])
def test_check_env_every_obs_mode(kwargs):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = NeedlePickEnv(**kwargs)
    check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=False)
    env.close()


@pytest.mark.parametrize("kwargs, bad", [
    ({"dsa_renderer": "gpu"}, "'gpu'"), ({"mask_source": "depth"}, "'depth'"),
    ({"zoom_margin": -1}, "-1"),
])
def test_bad_pipeline_kwargs(kwargs, bad):
    with pytest.raises(ValueError, match=bad):
        NeedlePickEnv(obs_mode="dsa", **kwargs)


# ---------------------------------------------------------------- Virtual Clutch


def test_clutch_replaces_the_first_actions_with_idle():
    env = VirtualClutch(gym.make("NeedlePick-v0"), h_clutch=6)
    _, info = env.reset(seed=0)
    assert info["clutch_engaged"]
    scene = env.unwrapped.scene
    start = scene.tip.copy()
    for _ in range(6):
        _, r, _, _, info = env.step(Z_PLUS)  # would move 2 mm
        assert info["clutch_engaged"] and r == -0.001
        np.testing.assert_allclose(scene.tip, start)
    _, _, _, _, info = env.step(Z_PLUS)
    assert not info["clutch_engaged"]
    assert scene.tip[2] == pytest.approx(start[2] + 2.0)
    env.reset(seed=1)
    assert env.unwrapped._t == 0  # the clutch restarts with each episode
    for _ in range(6):
        env.step(Z_PLUS)
    assert env.unwrapped._t == 6  # idle steps count towards the horizon


def test_clutch_opens_a_closed_jaw_and_can_be_disabled():
    env = VirtualClutch(gym.make("NeedlePick-v0"), h_clutch=3)
    env.reset(seed=0)
    env.unwrapped.scene.set_jaw(True)
    env.step(X_MINUS)
    assert not env.unwrapped.scene.jaw_closed
    off = VirtualClutch(gym.make("NeedlePick-v0"), h_clutch=0)
    _, info = off.reset(seed=0)
    start = off.unwrapped.scene.tip.copy()
    _, _, _, _, info = off.step(Z_PLUS)
    assert not info["clutch_engaged"] and off.unwrapped.scene.tip[2] == pytest.approx(start[2] + 2)
    with pytest.raises(ValueError, match="h_clutch"):
        VirtualClutch(gym.make("NeedlePick-v0"), h_clutch=-1)
    with pytest.raises(ValueError, match="invalid action"):
        env.reset(seed=0)
        env.step(42)


def test_scalar_rows_read_back_what_was_written():
    from needlebench.tasks.dsa import _finish, read_scalars

    blank = np.zeros((dsa.OUT, dsa.OUT), np.uint8)
    for jaw in (False, True):
        for state in range(dsa.N_FSM_STATES):
            assert read_scalars(_finish(blank, blank, blank, None, jaw, state)) == (jaw, state)
