"""``NeedlePickEnv``: pick a surgical needle off a plane with a two-jaw gripper.

Every public quantity is in millimetres and radians (the simulator runs at a scaled world).

**Actions** ``Discrete(9)``: 0 x−, 1 x+, 2 y−, 3 y+, 4 z−, 5 z+ (2 mm each), 6 yaw−, 7 yaw+
(10° each), 8 toggle the jaw. ``step`` also takes the internal idle action :data:`IDLE` (9),
outside the action space: it replaces moves that would leave the workspace, and the Virtual
Clutch sends it.

**Observations** (``obs_mode``):

- ``"state"``: ``Box((17,), float32)``, privileged; fields and bounds in :data:`STATE_FIELDS`.
- ``"rgbd"``: ``Dict`` with ``rgb`` ``(S, S, 3)`` uint8, ``depth`` ``(S, S, 1)`` uint8 over
  :data:`~needlebench.tasks.camera.DEPTH_RANGE_MM` (depth noise applies here), ``depth_mm``
  ``(S, S)`` float32 (noise-free metric depth), ``segmentation`` ``(S, S)`` uint8 labels
  (0 background, 1 plane, 2 needle, 3 gripper), ``gripper_state`` ``Discrete(2)`` (1 = jaw
  closed) and ``fsm_state`` ``Discrete(4)``. ``S`` is ``image_size`` (600).
- ``"dsa"``: ``Box(0, 255, (64, 64, 3), uint8)``, Dynamic Spotlight Adaptation
  (:mod:`needlebench.tasks.dsa`) from the noisy depth; ``dsa_renderer="fast"`` (default,
  off-axis zoom render) or ``"exact"`` (segment and crop the full ``S`` × ``S`` frame);
  ``zoom_margin`` (0.3) and ``mask_source`` (``"color"`` or ``"sim"``) as in the paper.
- ``"mixed"``: ``Dict`` with ``image`` ``(64, 64, 3)`` uint8 (the DreamerV2 baseline's mixed
  red/blue, blue, depth image) and the two scalars. ``"fast"`` renders it at 64 × 64,
  ``"exact"`` area-resizes the full frame.

**Rewards and termination**: the task FSM (:mod:`needlebench.tasks.fsm`): success +1 and
``terminated``; timeout at step 100 −0.1 and ``truncated``; out of workspace −0.01; else −0.001.
``info`` carries ``fsm_state``, ``is_success``, ``grasped``, ``lift_mm`` and
``out_of_workspace`` on every step.

**Initial state** (from ``self.np_random``): gripper tip uniform over the workspace's x/y (2 mm
in from its edges) at 10.0–10.4 mm above the plane, yaw ±80°, jaw open; needle flat in the
central region (:data:`NEEDLE_REGION_MM`), yaw ±180°. ``reset(options=...)`` accepts
``needle_pose=(x, y, yaw)`` and ``gripper_pose=(x, y, z, yaw)`` to construct a scene.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import dsa, fsm
from .camera import CLIP_MM, Camera, depth_to_uint8
from .needles import Needle, make_needle, sample_needle
from .scene import Scene

WORKSPACE_MM = np.array([[-20.0, 20.0], [-30.0, 30.0], [0.0, 30.0]])  # 40 × 60 × 30
NEEDLE_REGION_MM = np.array([[-8.0, 8.0], [-12.0, 12.0]])
START_HEIGHT_MM = (10.0, 10.4)
START_YAW = np.radians(80.0)
STEP_MM, STEP_YAW = 2.0, np.radians(10.0)

# (dx, dy, dz, dyaw, toggle) per action; index 9 is the internal idle action.
ACTIONS = np.array(
    [
        [-STEP_MM, 0, 0, 0, 0], [STEP_MM, 0, 0, 0, 0],
        [0, -STEP_MM, 0, 0, 0], [0, STEP_MM, 0, 0, 0],
        [0, 0, -STEP_MM, 0, 0], [0, 0, STEP_MM, 0, 0],
        [0, 0, 0, -STEP_YAW, 0], [0, 0, 0, STEP_YAW, 0],
        [0, 0, 0, 0, 1],
        [0, 0, 0, 0, 0],
    ]
)
ACTION_NAMES = ("x-", "x+", "y-", "y+", "z-", "z+", "yaw-", "yaw+", "toggle_jaw")
N_ACTIONS = len(ACTION_NAMES)
TOGGLE, IDLE = 8, 9

# name: (low, high); values are clipped to these bounds.
STATE_FIELDS = {
    "tip_x_mm": (-20, 20), "tip_y_mm": (-30, 30), "tip_z_mm": (0, 30),
    "sin_yaw": (-1, 1), "cos_yaw": (-1, 1), "jaw_closed": (0, 1), "grasped": (0, 1),
    "needle_x_mm": (-100, 100), "needle_y_mm": (-100, 100), "needle_z_mm": (-10, 60),
    "needle_qx": (-1, 1), "needle_qy": (-1, 1), "needle_qz": (-1, 1), "needle_qw": (-1, 1),
    "lift_mm": (-20, 60), "fsm_state": (0, 3), "time_fraction": (0, 1),
}
_STATE_LOW, _STATE_HIGH = np.array(list(STATE_FIELDS.values()), dtype=np.float32).T
OBS_MODES = ("state", "rgbd", "dsa", "mixed")
DSA_RENDERERS = ("fast", "exact")


class NeedlePickEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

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
    ) -> None:
        if obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {obs_mode!r}; choose one of {', '.join(OBS_MODES)}")
        if dsa_renderer not in DSA_RENDERERS:
            raise ValueError(f"unknown dsa_renderer {dsa_renderer!r}; choose 'fast' or 'exact'")
        if mask_source not in dsa.MASK_SOURCES:
            raise ValueError(f"unknown mask_source {mask_source!r}; choose 'color' or 'sim'")
        if not (isinstance(zoom_margin, (int, float)) and 0.0 <= zoom_margin <= 5.0):
            raise ValueError(f"zoom_margin must be a number in [0, 5], got {zoom_margin!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"unsupported render_mode {render_mode!r}; use 'rgb_array' or None")
        if not (isinstance(depth_noise, (int, float)) and 0.0 <= depth_noise <= 1.0):
            raise ValueError(f"depth_noise must be a number in [0, 1], got {depth_noise!r}")
        if not (isinstance(image_size, (int, np.integer)) and 16 <= image_size <= 2048):
            raise ValueError(f"image_size must be an integer in [16, 2048], got {image_size!r}")
        if not (isinstance(horizon, (int, np.integer)) and horizon >= 1):
            raise ValueError(f"horizon must be a positive integer, got {horizon!r}")
        self._random_needle = needle == "random"
        self._needle: Needle = None if self._random_needle else make_needle(needle)
        self.obs_mode = obs_mode
        self.depth_noise = float(depth_noise)
        self.image_size = int(image_size)
        self.render_mode = render_mode
        self.horizon = int(horizon)
        self.dsa_renderer, self.zoom_margin, self.mask_source = dsa_renderer, zoom_margin, mask_source

        self.action_space = spaces.Discrete(N_ACTIONS)
        scalars = {"gripper_state": spaces.Discrete(2),
                   "fsm_state": spaces.Discrete(len(fsm.FSMState))}
        if obs_mode == "state":
            self.observation_space = spaces.Box(_STATE_LOW, _STATE_HIGH, dtype=np.float32)
        elif obs_mode == "dsa":
            self.observation_space = spaces.Box(0, 255, (dsa.OUT, dsa.OUT, 3), np.uint8)
        elif obs_mode == "mixed":
            self.observation_space = spaces.Dict(
                {"image": spaces.Box(0, 255, (dsa.OUT, dsa.OUT, 3), np.uint8), **scalars})
        else:
            s = self.image_size
            self.observation_space = spaces.Dict({
                "rgb": spaces.Box(0, 255, (s, s, 3), np.uint8),
                "depth": spaces.Box(0, 255, (s, s, 1), np.uint8),
                "depth_mm": spaces.Box(0.0, CLIP_MM[1], (s, s), np.float32),
                "segmentation": spaces.Box(0, 3, (s, s), np.uint8),
                **scalars,
            })
        self.scene = Scene()
        self.camera = Camera(self.scene, self.image_size)
        self.spotlight = dsa.FastSpotlight(self.camera, zoom_margin, mask_source)
        self._t = 0
        self._needle_z0 = 0.0
        self._fsm_state = fsm.FSMState.IN_PROGRESS
        self._noise_rng: np.random.Generator | None = None

    # ------------------------------------------------------------ gym API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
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
        if "needle_pose" in options:
            nx, ny, nyaw = self._pose_option(options.pop("needle_pose"), 3, "needle_pose")
            nxy = np.array([nx, ny])
        if "gripper_pose" in options:
            *tip, yaw = self._pose_option(options.pop("gripper_pose"), 4, "gripper_pose")
            tip = np.array(tip)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; "
                             "known: needle_pose, gripper_pose")
        self.scene.place_needle(needle, nxy, nyaw)
        self.scene.place_gripper(tip, yaw)
        self._needle_z0 = float(self.scene.needle_pose()[0][2])
        self._t = 0
        self._fsm_state = fsm.FSMState.IN_PROGRESS
        return self._observe(), self._info(False)

    @staticmethod
    def _pose_option(value, n: int, name: str) -> list[float]:
        arr = np.asarray(value, dtype=float).ravel()
        if arr.shape != (n,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"reset option {name} must be {n} finite numbers, got {value!r}")
        return arr.tolist()

    def step(self, action):
        a = self._check_action(action)
        self._t += 1
        out = self._apply(a)
        lift = self._lift()
        outcome = fsm.transition(self.scene.grasped, lift, out, self._t, self.horizon)
        self._fsm_state = outcome.state
        obs = self._observe()
        return obs, outcome.reward, outcome.terminated, outcome.truncated, self._info(out, lift)

    def render(self):
        if self.render_mode == "rgb_array":
            return self.camera.render(segmentation=False).rgb
        return None

    def close(self) -> None:
        if getattr(self, "scene", None) is not None:
            self.scene.close()
            self.scene = None

    # ------------------------------------------------------------ dynamics

    def _check_action(self, action) -> int:
        arr = np.asarray(action)
        if arr.size != 1 or arr.dtype.kind not in "iu" or isinstance(action, bool):
            raise ValueError(
                f"invalid action {action!r}: expected an integer in 0..{N_ACTIONS - 1}"
            )
        a = int(arr.reshape(()))
        if not 0 <= a <= IDLE:
            raise ValueError(f"invalid action {a}: expected an integer in 0..{N_ACTIONS - 1} "
                             f"(or the internal idle action {IDLE})")
        return a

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
            return {"image": dsa.mixed_image(frame.rgb, self._noisy(depth_to_uint8(frame.depth_mm))),
                    **scalars}
        frame = self.camera.render(segmentation=mode == "rgbd" or self.mask_source == "sim")
        depth = self._noisy(depth_to_uint8(frame.depth_mm))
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
        return np.clip(vec, _STATE_LOW, _STATE_HIGH)

    def _info(self, out: bool, lift: float | None = None) -> dict[str, Any]:
        return {
            "fsm_state": self._fsm_state,
            "is_success": self._fsm_state == fsm.FSMState.SUCCESS,
            "grasped": self.scene.grasped,
            "lift_mm": self._lift() if lift is None else lift,
            "out_of_workspace": out,
        }
