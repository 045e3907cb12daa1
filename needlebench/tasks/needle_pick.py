"""``NeedlePickEnv``: the needle-picking task (its contract is the class docstring)."""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from . import dsa, fsm
from .actions import ACTIONS, IDLE, N_ACTIONS, WORKSPACE_MM
from .arguments import RENDER_MODES, STATE_HIGH, STATE_LOW, check_arguments, observation_space, reset_poses
from .camera import Camera
from .needle_spec import make_needle
from .needles import Needle, sample_needle
from .scene import PLANE_HALF_MM, Scene
from .versions import get_version

NEEDLE_REGION_MM = np.array([[-8.0, 8.0], [-12.0, 12.0]])
START_HEIGHT_MM = (10.0, 10.4)
START_YAW = np.radians(80.0)


class NeedlePickEnv(gym.Env):
    """Pick a surgical needle off a plane with a two-jaw gripper (PyBullet, after Lin et al.).

    ## Description

    A dVRK-like gripper above a plane with a needle lying on it (:mod:`~needlebench.tasks.scene`,
    :mod:`~needlebench.tasks.needles`) must grasp the needle and lift it. Every public quantity
    is in millimetres and radians.

    ## Action Space

    ``Discrete(9)`` (:data:`ACTION_NAMES`): 0 x−, 1 x+, 2 y−, 3 y+, 4 z−, 5 z+ (2 mm each),
    6 yaw−, 7 yaw+ (10° each), 8 toggle the jaw. A move that would leave the 40 × 60 × 30 mm
    workspace (:data:`WORKSPACE_MM`) is replaced by idle. ``step`` refuses anything its space
    does not contain; idle itself is internal, reached only through :meth:`idle_next_step`
    (the Virtual Clutch's way).

    ## Observation Space

    By ``obs_mode``:

    - ``"state"``: ``Box((17,), float32)``, privileged; fields and bounds in :data:`STATE_FIELDS`.
    - ``"rgbd"``: ``Dict`` with ``rgb`` ``(S, S, 3)`` uint8, ``depth`` ``(S, S, 1)`` uint8 by
      the version's depth code (:class:`~needlebench.tasks.versions.CameraSpec`; depth noise
      applies here), ``depth_mm``
      ``(S, S)`` float32 (noise-free metric depth), ``segmentation`` ``(S, S)`` uint8 labels
      (0 background, 1 plane, 2 needle, 3 gripper), ``gripper_state`` ``Discrete(2)`` (1 = jaw
      closed) and ``fsm_state`` ``Discrete(4)``; ``S`` is ``image_size``.
    - ``"dsa"``: ``Box(0, 255, (64, 64, 3), uint8)``, Dynamic Spotlight Adaptation
      (:mod:`~needlebench.tasks.dsa`) from the noisy depth.
    - ``"mixed"``: ``Dict`` with ``image`` ``(64, 64, 3)`` uint8 (the DreamerV2 baseline's mixed
      red/blue, blue, depth image) and the two scalars.

    ## Rewards

    The task FSM (:mod:`~needlebench.tasks.fsm`): success (grasped, lifted ≥ 6 mm) +1; the
    horizon's last step −0.1; a move replaced by idle at the workspace's edge −0.01; else −0.001.

    ## Starting State

    From ``self.np_random``: gripper tip uniform over the workspace's x/y (2 mm in from its
    edges) at 10.0–10.4 mm above the plane, yaw ±80°, jaw open; needle flat in the central region
    (:data:`NEEDLE_REGION_MM`), yaw ±180°. ``reset(options=...)`` takes ``needle_pose=(x, y,
    yaw)`` (the needle on the 200 × 200 mm plane) and ``gripper_pose=(x, y, z, yaw)`` (the tip
    in the workspace); yaws within ±2π; anything else is refused. Every episode runs in a freshly
    built world: the same seed gives the same episode whatever ran before.

    ## Episode End

    ``terminated`` on success; ``truncated`` on step ``horizon``. The env truncates itself: the
    registered ids add no ``TimeLimit`` (``spec.max_episode_steps`` is ``None``), so
    ``gym.make(id, horizon=200)`` runs 200 steps. A ``step`` after the end raises
    :class:`gymnasium.error.ResetNeeded`. ``info`` carries ``fsm_state``, ``is_success``,
    ``grasped``, ``lift_mm`` and ``out_of_workspace`` on every step.

    ## Arguments

    - ``needle``: ``"standard"``, ``"small"``, ``"large"``, ``"irregular1"``, ``"irregular2"``,
      ``"random"`` (a new procedural needle every episode), a held-out needle
      (``"heldout-straight"``, ... :data:`~needlebench.tasks.heldout.HELDOUT`) or a mesh path
      (millimetres, lying flat; :func:`~needlebench.tasks.needle_spec.mesh_needle`).
    - ``obs_mode``: ``"state"`` (default), ``"rgbd"``, ``"dsa"``, ``"mixed"``.
    - ``depth_noise``: η in [0, 1]; noise 255·η·N(0, 1) on the uint8 depth, from its own stream.
    - ``image_size``: ``S``, 16–2048 (600). ``render_mode``: ``None`` or ``"rgb_array"``.
    - ``horizon``: steps per episode (100).
    - ``dsa_renderer``: ``"fast"`` (off-axis zoom render at 64 × 64) or ``"exact"`` (segment and
      crop the full frame; for ``"mixed"``, area-resize it); ``zoom_margin`` (0.3, in [0, 5])
      and ``mask_source`` (``"color"`` or ``"sim"``) as in the paper.
    - ``version``: the scene's look, ``0`` or ``1`` (:mod:`~needlebench.tasks.versions`); the
      ``-v1`` ids pass ``version=1``.

    ## Version History

    - v1: the gripper as the authors' camera sees it: jaws and wrist drawn at the dVRK tool's
      size, the shaft out of the gripper's masks, a closer and lower camera, depth near =
      bright at 4.25 levels per mm (``docs/fidelity.md``). Physics, actions, rewards and the
      ``state`` observation are v0's.
    - v0: initial release. Since: ``step`` refuses the internal idle action 9 and steps after
      the end; the ids carry no ``TimeLimit``; an episode no longer depends on the ones before
      it in the same env (it used to, slightly, after grasps and pushes).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 10}

    def __init__(
        self,
        needle: str | os.PathLike = "standard",
        obs_mode: str = "state",
        depth_noise: float = 0.0,
        image_size: int = 600,
        render_mode: str | None = None,
        horizon: int = fsm.HORIZON,
        dsa_renderer: str = "fast",
        zoom_margin: float = dsa.ZOOM_MARGIN,
        mask_source: str = "color",
        version: int = 0,
    ) -> None:
        self.version = get_version(version)
        check_arguments(obs_mode, depth_noise, image_size, render_mode, horizon, dsa_renderer,
                        zoom_margin, mask_source)
        self._random_needle = isinstance(needle, str) and needle == "random"
        self._needle: Needle = None if self._random_needle else make_needle(needle)
        self.obs_mode = obs_mode
        self.depth_noise = float(depth_noise)
        self.image_size = int(image_size)
        self.render_mode = render_mode
        self.horizon = int(horizon)
        self.dsa_renderer, self.zoom_margin, self.mask_source = dsa_renderer, zoom_margin, mask_source

        self.action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = observation_space(obs_mode, self.image_size)
        self.scene = Scene(self.version.gripper)
        self.camera = Camera(self.scene, self.image_size, self.version.camera)
        self.spotlight = dsa.FastSpotlight(self.camera, zoom_margin, mask_source)
        self._t = 0
        self._needle_z0 = 0.0
        self._fsm_state = fsm.FSMState.IN_PROGRESS
        self._noise_rng: np.random.Generator | None = None
        self._ended = True  # no episode yet
        self._idle_next = False

    # ------------------------------------------------------------ gym API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new episode in a freshly built world (``options``: ``needle_pose``,
        ``gripper_pose``; see *Starting State*); returns ``(obs, info)``."""
        poses = reset_poses(options)
        super().reset(seed=seed)
        rng = self.np_random
        needle = sample_needle(rng) if self._random_needle else self._needle
        tip = np.array([rng.uniform(*(WORKSPACE_MM[0] + [2, -2])),
                        rng.uniform(*(WORKSPACE_MM[1] + [2, -2])),
                        rng.uniform(*START_HEIGHT_MM)])
        yaw = rng.uniform(-START_YAW, START_YAW)
        nxy = np.array([rng.uniform(*NEEDLE_REGION_MM[0]), rng.uniform(*NEEDLE_REGION_MM[1])])
        nyaw = rng.uniform(-np.pi, np.pi)
        # Depth noise has its own stream so the initial states of one seed do not depend on
        # the noise level.
        self._noise_rng = np.random.default_rng(rng.integers(2**63))
        if "needle_pose" in poses:
            *nxy, nyaw = poses["needle_pose"]
            reach = PLANE_HALF_MM - max(needle.footprint) / 2
            if max(abs(nxy[0]), abs(nxy[1])) > reach:
                raise ValueError(f"reset option needle_pose={options['needle_pose']!r} puts the "
                                 f"needle off the plane (|x|, |y| <= {reach:.0f} mm for it)")
        if "gripper_pose" in poses:
            *tip, yaw = poses["gripper_pose"]
        self.scene.place_needle(needle, nxy, nyaw)
        self.scene.place_gripper(tip, yaw)
        self._needle_z0 = float(self.scene.needle_pose()[0][2])
        self._t = 0
        self._fsm_state = fsm.FSMState.IN_PROGRESS
        self._ended, self._idle_next = False, False
        return self._observe(), self._info(False)

    def step(self, action):
        """One action of ``Discrete(9)``; returns ``(obs, reward, terminated, truncated,
        info)`` (see *Rewards* and *Episode End*)."""
        idle, self._idle_next = self._idle_next, False
        if self._ended:
            raise ResetNeeded("NeedlePickEnv.step called after the episode ended (terminated or "
                              "truncated) or before the first reset: call reset() first")
        a = self.check_action(action)
        if idle:
            a = IDLE
        self._t += 1
        out = self._apply(a)
        lift = self._lift()
        outcome = fsm.transition(self.scene.grasped, lift, out, self._t, self.horizon)
        self._fsm_state = outcome.state
        self._ended = outcome.terminated or outcome.truncated
        obs = self._observe()
        return obs, outcome.reward, outcome.terminated, outcome.truncated, self._info(out, lift)

    def idle_next_step(self) -> None:
        """Make the next :meth:`step` idle: its action is still checked but not carried out.

        How a wrapper (the Virtual Clutch, :class:`~needlebench.tasks.wrappers.VirtualClutch`)
        reaches the internal idle action through the wrappers below it: it calls this, then
        steps its inner env with the agent's action as usual. Only the next step is affected.
        """
        self._idle_next = True

    def render(self):
        """The camera's RGB frame with ``render_mode="rgb_array"``, else ``None``."""
        if self.render_mode == "rgb_array":
            return self.camera.render(segmentation=False).rgb
        return None

    def close(self) -> None:
        """Disconnect the PyBullet world."""
        if getattr(self, "scene", None) is not None:
            self.scene.close()
            self.scene = None

    # ------------------------------------------------------------ dynamics

    def check_action(self, action: Any) -> int:
        """``action`` as an int if the action space contains it, else a ValueError naming it."""
        if isinstance(action, (bool, np.bool_)) or not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}: expected an integer in "
                             f"0..{N_ACTIONS - 1} (an int or a 0-d integer array)")
        return int(action)

    def in_workspace(self, tip: np.ndarray) -> bool:
        eps = 1e-9
        return bool(np.all(tip >= WORKSPACE_MM[:, 0] - eps) & np.all(tip <= WORKSPACE_MM[:, 1] + eps))

    def _apply(self, action: int) -> bool:
        """Carry out ``action`` (or idle); returns whether the workspace guard fired."""
        scene = self.scene
        dx, dy, dz, dyaw, toggle = ACTIONS[action]
        target = scene.tip + [dx, dy, dz]
        out = not self.in_workspace(target)
        if out:
            target, dyaw = scene.tip, 0.0
        if toggle:
            scene.set_jaw(not scene.jaw_closed)
        scene.move(target, scene.yaw + dyaw)
        return out

    def _lift(self) -> float:
        return float(self.scene.needle_pose()[0][2] - self._needle_z0)

    # ------------------------------------------------------------ observations

    def _noisy(self, depth: np.ndarray) -> np.ndarray:
        """Depth noise 255·η·N(0, 1) on a uint8 depth image, clipped (identity for η = 0)."""
        if self.depth_noise == 0:
            return depth
        noise = self._noise_rng.standard_normal(depth.shape) * (255.0 * self.depth_noise)
        return np.clip(np.rint(depth + noise), 0, 255).astype(np.uint8)

    def _observe(self):
        mode, fast = self.obs_mode, self.dsa_renderer == "fast"
        if mode == "state":
            return self.state_vector()
        jaw, state = self.scene.jaw_closed, int(self._fsm_state)
        scalars = {"gripper_state": np.int64(jaw), "fsm_state": np.int64(state)}
        if mode == "dsa" and fast:
            return self.spotlight(self._noisy, jaw, state)
        if mode == "mixed" and fast:
            frame = self.camera.render(segmentation=False, size=dsa.OUT)
            return {"image": dsa.mixed_image(frame.rgb, self._noisy(self.camera.depth_uint8(frame.depth_mm))),
                    **scalars}
        frame = self.camera.render(segmentation=mode == "rgbd" or self.mask_source == "sim")
        depth = self._noisy(self.camera.depth_uint8(frame.depth_mm))
        if mode == "dsa":
            return dsa.dsa_exact(frame.rgb, depth, frame.segmentation, jaw, state,
                                 self.zoom_margin, self.mask_source)
        if mode == "mixed":
            return {"image": dsa.mixed_image(frame.rgb, depth), **scalars}
        return {"rgb": frame.rgb, "depth": depth[..., None], "depth_mm": frame.depth_mm,
                "segmentation": frame.segmentation, **scalars}

    def state_vector(self) -> np.ndarray:
        """The privileged state (fields :data:`STATE_FIELDS`), whatever ``obs_mode`` is."""
        s = self.scene
        pos, quat = s.needle_pose()
        vec = np.array(
            [*s.tip, np.sin(s.yaw), np.cos(s.yaw), s.jaw_closed, s.grasped, *pos, *quat,
             self._lift(), int(self._fsm_state), self._t / self.horizon],
            dtype=np.float32,
        )
        return np.clip(vec, STATE_LOW, STATE_HIGH)

    def _info(self, out: bool, lift: float | None = None) -> dict[str, Any]:
        return {
            "fsm_state": self._fsm_state,
            "is_success": self._fsm_state == fsm.FSMState.SUCCESS,
            "grasped": self.scene.grasped,
            "lift_mm": self._lift() if lift is None else lift,
            "out_of_workspace": out,
        }
