"""The scripted demonstrator: plans a grasp from the privileged needle pose.

Each step it re-plans from the simulator state, so it recovers when the needle is pushed:

1. grasped → lift (z+);
2. jaw closed without a grasp → open it;
3. otherwise pick the grasp point on the needle that needs the fewest actions: the jaws must
   open across the wire's tangent (yaw is symmetric under 180°), the 2 mm position lattice
   reachable from the current tip must land within :data:`MAX_OFFSET_MM` of the wire, and no
   other part of the wire may lie under a jaw blade;
4. at a safe height, move along the axis with the larger remaining offset (so that the action
   follows the direction to the grasp point, which the camera sees), rotate once above it,
   descend as far as the workspace allows, and close the jaw.

It emits the task's 9 discrete actions, so its episodes are valid demonstrations.
"""

from __future__ import annotations

import numpy as np

from ..tasks.needle_pick import (
    STEP_MM,
    STEP_YAW,
    TOGGLE,
    WORKSPACE_MM,
    X_MINUS,
    X_PLUS,
    Y_MINUS,
    Y_PLUS,
    YAW_MINUS,
    YAW_PLUS,
    Z_MINUS,
    Z_PLUS,
)
from ..tasks.scene import JAW_LENGTH_MM, JAW_OPEN_RAD
from .base import Agent

MAX_OFFSET_MM = 1.2
SAFE_HEIGHT_MM = 3.0
_END_MARGIN = 0.12  # fraction of the needle's length kept clear of the grasp at each end
_BLADE_U = JAW_LENGTH_MM * np.sin(JAW_OPEN_RAD)  # jaw tip distance from the centre, open


def _wrap_half_turn(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [−90°, 90°): the two-jaw gripper looks the same rotated by 180°."""
    return (a + np.pi / 2) % np.pi - np.pi / 2


def plan(tip: np.ndarray, yaw: float, jaw_closed: bool, grasped: bool,
         points: np.ndarray, tangents: np.ndarray, arc: np.ndarray, wire_radius: float) -> int:
    """The next action for a gripper at ``tip``/``yaw`` and a needle centreline in world mm."""
    if grasped:
        return Z_PLUS
    if jaw_closed:
        return TOGGLE
    keep = (arc >= _END_MARGIN * arc[-1]) & (arc <= (1 - _END_MARGIN) * arc[-1])
    cand, tan = points[keep], tangents[keep]
    want_yaw = np.arctan2(tan[:, 1], tan[:, 0]) + np.pi / 2
    k_yaw = np.rint(_wrap_half_turn(want_yaw - yaw) / STEP_YAW)
    k_xy = np.rint((cand[:, :2] - tip[:2]) / STEP_MM)
    lattice = tip[:2] + STEP_MM * k_xy
    final_yaw = yaw + STEP_YAW * k_yaw

    # Offsets of every wire point in each candidate's final jaw frame (u: opening direction).
    rel = points[None, :, :2] - lattice[:, None, :]
    c, s = np.cos(final_yaw)[:, None], np.sin(final_yaw)[:, None]
    u = rel[..., 0] * c + rel[..., 1] * s
    v = -rel[..., 0] * s + rel[..., 1] * c
    offset = np.min(np.hypot(u, v), axis=1)
    blocked = np.any((np.abs(u) > _BLADE_U - 1.0 - wire_radius) & (np.abs(u) < _BLADE_U + 1.0 + wire_radius)
                     & (np.abs(v) < 1.0 + wire_radius), axis=1)
    inside = np.all((lattice >= WORKSPACE_MM[:2, 0]) & (lattice <= WORKSPACE_MM[:2, 1]), axis=1)
    steps = np.abs(k_yaw) + np.abs(k_xy).sum(axis=1)
    cost = steps + 3.0 * offset + 1000.0 * ((offset > MAX_OFFSET_MM) | blocked | ~inside)
    best = int(np.argmin(cost))
    ky, (kx, kyy) = k_yaw[best], k_xy[best]

    if ky or kx or kyy:
        if tip[2] < SAFE_HEIGHT_MM:
            return Z_PLUS
        if kx or kyy:  # the larger lateral offset first (x on ties)
            if abs(kx) >= abs(kyy):
                return X_PLUS if kx > 0 else X_MINUS
            return Y_PLUS if kyy > 0 else Y_MINUS
        return YAW_PLUS if ky > 0 else YAW_MINUS
    if tip[2] - STEP_MM >= WORKSPACE_MM[2, 0]:
        return Z_MINUS
    return TOGGLE


class ScriptedAgent(Agent):
    """Demonstrator bound to one environment (it reads the privileged state, not ``obs``)."""

    name = "scripted"
    obs_mode = "state"

    def __init__(self, env=None, seed: int = 0) -> None:
        super().__init__(seed)
        self.env = env

    def bind(self, env) -> None:
        self.env = env

    def act(self, obs=None) -> int:
        scene = self.env.unwrapped.scene
        points, tangents = scene.needle_world()
        needle = scene.needle
        return plan(scene.tip, scene.yaw, scene.jaw_closed, scene.grasped, points, tangents,
                    needle.arc_length, needle.wire_radius)
