"""The scripted demonstrator: plans a grasp from the privileged needle pose.

Each step it re-plans from the simulator state, so it recovers when the needle is pushed. Its
choice depends on what the camera shows (where the needle and the gripper are), not on ties
between equally short plans, as the authors' oracle (one grasp point fixed in the needle's
frame, one axis at a time in a fixed order):

1. grasped → lift (z+);
2. jaw closed without a grasp → open it;
3. the grasp point: the first point of the needle, in the order of distance from the middle of
   its arc (ends excluded), where the jaws opened across the wire's tangent hold no other part
   of the wire under a blade. It depends on the needle's shape alone, so it is one point fixed
   in the needle's frame for the whole episode;
4. the target: the point of the 2 mm lattice reachable from the tip nearest the grasp point
   that lies within :data:`MAX_OFFSET_MM` of the wire, with no wire under a blade, inside the
   workspace (else the next grasp point), with the yaw rounded to the 10° lattice;
5. move along x until aligned, then y, then yaw (rising first if below
   :data:`SAFE_HEIGHT_MM`); then descend as far as the workspace allows and close the jaw.
   ``approach="high"`` (the default) aligns at the height the episode starts at;
   ``approach="low"`` first descends to the safe height, where the DSA zoom box around the
   needle shows the jaws as they align (at the start height they lie above it). The authors'
   oracle orders it otherwise: x and y at a pre-grasp height above the needle, then down, then
   the yaw (``docs/fidelity.md`` measures ours).

It emits the task's 9 discrete actions, so its episodes are valid demonstrations.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..tasks.actions import (
    ACTIONS,
    JAW_LENGTH_MM,
    JAW_OPEN_RAD,
    N_ACTIONS,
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
from .base import Agent
from .spec import register_agent

MAX_OFFSET_MM = 1.2
SAFE_HEIGHT_MM = 3.0
APPROACHES = ("high", "low")  # where the demonstrator aligns (step 5 above)
_END_MARGIN = 0.12  # fraction of the needle's length kept clear of the grasp at each end
_BLADE_U = JAW_LENGTH_MM * np.sin(JAW_OPEN_RAD)  # jaw tip distance from the centre, open


def _wrap_half_turn(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [−90°, 90°): the two-jaw gripper looks the same rotated by 180°."""
    return (a + np.pi / 2) % np.pi - np.pi / 2


def _blocked(points: np.ndarray, centre: np.ndarray, yaw: np.ndarray, wire_radius: float
             ) -> np.ndarray:
    """Whether a jaw centred at each ``centre`` (n, 2) with ``yaw`` (n,) has wire under a blade."""
    rel = points[None, :, :2] - centre[:, None, :]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    u = rel[..., 0] * c + rel[..., 1] * s  # the jaws' opening direction
    v = -rel[..., 0] * s + rel[..., 1] * c
    return np.any((np.abs(u) > _BLADE_U - 1.0 - wire_radius) & (np.abs(u) < _BLADE_U + 1.0 + wire_radius)
                  & (np.abs(v) < 1.0 + wire_radius), axis=1)


def grasp_order(points: np.ndarray, tangents: np.ndarray, arc: np.ndarray,
                wire_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Candidate grasp points (indices into ``points``), best first, and each one's jaw yaw.

    The order is a property of the needle's shape (distance from the middle of the arc; points
    whose jaw would hold other wire under a blade last), the same in any pose."""
    keep = np.flatnonzero((arc >= _END_MARGIN * arc[-1]) & (arc <= (1 - _END_MARGIN) * arc[-1]))
    want = np.arctan2(tangents[keep, 1], tangents[keep, 0]) + np.pi / 2
    clear = ~_blocked(points, points[keep, :2], want, wire_radius)
    order = np.lexsort((np.abs(arc[keep] - arc[-1] / 2), ~clear))
    return keep[order], want[order]


def plan(tip: np.ndarray, yaw: float, jaw_closed: bool, grasped: bool,
         points: np.ndarray, tangents: np.ndarray, arc: np.ndarray, wire_radius: float,
         order: tuple[np.ndarray, np.ndarray] | None = None, approach: str = "high") -> int:
    """The next action for a gripper at ``tip``/``yaw`` and a needle centreline in world mm
    (``order``: :func:`grasp_order` of the needle, when known; ``approach``: one of
    :data:`APPROACHES`)."""
    if grasped:
        return Z_PLUS
    if jaw_closed:
        return TOGGLE
    grid = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)], float)
    target = None
    order = grasp_order(points, tangents, arc, wire_radius) if order is None else order
    for index, want in zip(*order):
        k_yaw = float(np.rint(_wrap_half_turn(want - yaw) / STEP_YAW))
        final_yaw = np.full(len(grid), yaw + STEP_YAW * k_yaw)
        k_xy = np.rint((points[index, :2] - tip[:2]) / STEP_MM) + grid
        lattice = tip[:2] + STEP_MM * k_xy
        offset = np.min(np.linalg.norm(points[None, :, :2] - lattice[:, None, :], axis=-1), axis=1)
        inside = np.all((lattice >= WORKSPACE_MM[:2, 0]) & (lattice <= WORKSPACE_MM[:2, 1]), axis=1)
        ok = (offset <= MAX_OFFSET_MM) & inside & ~_blocked(points, lattice, final_yaw, wire_radius)
        if ok.any():
            near = np.linalg.norm(lattice - points[index, :2], axis=1)
            best = int(np.argmin(np.where(ok, near, np.inf)))
            target = (k_xy[best, 0], k_xy[best, 1], k_yaw)
            break
    if target is None:  # no reachable grasp (the needle outside the workspace): wait above
        return Z_PLUS if tip[2] + STEP_MM <= WORKSPACE_MM[2, 1] else TOGGLE
    kx, ky, k_yaw = target
    if kx or ky or k_yaw:
        if tip[2] < SAFE_HEIGHT_MM:
            return Z_PLUS
        if approach == "low" and tip[2] - STEP_MM >= SAFE_HEIGHT_MM:
            return Z_MINUS
        if kx:
            return X_PLUS if kx > 0 else X_MINUS
        if ky:
            return Y_PLUS if ky > 0 else Y_MINUS
        return YAW_PLUS if k_yaw > 0 else YAW_MINUS
    if tip[2] - STEP_MM >= WORKSPACE_MM[2, 0]:
        return Z_MINUS
    return TOGGLE


_MAX_APPROACH = 60


def _moved(tip: np.ndarray, yaw: float, action: int) -> tuple[np.ndarray, float]:
    """Tip and yaw after a move (:data:`~needlebench.tasks.needle_pick.ACTIONS`)."""
    dx, dy, dz, dyaw, _ = ACTIONS[action]
    moved = np.asarray(tip, float) + (dx, dy, dz)
    if np.any(moved < WORKSPACE_MM[:, 0]) or np.any(moved > WORKSPACE_MM[:, 1]):
        return tip, yaw + dyaw  # the task replaces a move out of the workspace by idle
    return moved, yaw + dyaw


def approach_length(planner: Callable[..., int], tip: np.ndarray, yaw: float,
                    needle: tuple) -> float:
    """Steps until ``planner`` closes the open jaw on the wire (a kinematic roll-out: the
    needle stays where it lies; inf if it never closes)."""
    for n in range(1, _MAX_APPROACH + 1):
        action = planner(tip, yaw, False, False, *needle)
        if action == TOGGLE:
            return n
        tip, yaw = _moved(tip, yaw, action)
    return np.inf


def equally_good(tip: np.ndarray, yaw: float, needle: tuple,
                 planner: Callable[..., int] | None = None, memo: dict | None = None,
                 approach: str = "high", order: tuple | None = None) -> list[int]:
    """The actions after which the demonstrator (or ``planner``, with :func:`plan`'s
    signature) closes the open jaw on the wire as soon as after its own choice; ``needle`` is
    (points, tangents, arc, wire_radius). The moves commute, so this set has several actions
    whenever more than one axis is still off (whatever the tie order). ``memo`` (a dict kept
    for one needle pose) remembers the default planner's decisions (at ``approach``) across
    calls; ``order``: its :func:`grasp_order`, when known."""
    if planner is None:
        order = grasp_order(*needle) if order is None else order
        memo = {} if memo is None else memo

        def planner(tip, yaw, *state_and_needle):
            key = (*np.round(tip, 6), round(yaw, 9))
            if key not in memo:
                memo[key] = plan(tip, yaw, *state_and_needle, order=order, approach=approach)
            return memo[key]
    own = planner(tip, yaw, False, False, *needle)
    lengths = []
    for action in range(N_ACTIONS):
        if action == TOGGLE:  # closing early costs the reopening, unless it is the grasp
            n = 1 if own == TOGGLE else 2 + approach_length(planner, tip, yaw, needle)
        else:
            n = 1 + approach_length(planner, *_moved(tip, yaw, action), needle)
        lengths.append(n)
    return [a for a, n in enumerate(lengths) if n == lengths[own]]


OFFSET_FIELDS = ("dx_steps", "dy_steps", "dz_steps", "dyaw_steps")


def offset(tip: np.ndarray, yaw: float, needle: tuple,
           order: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """From the tip to the needle's first grasp point (:func:`grasp_order`, or ``order``), in
    action steps: x, y, z in 2 mm steps and the jaw yaw (wrapped to a half turn) in 10° steps;
    float32 (:data:`OFFSET_FIELDS`). A training target only: no observation carries it."""
    index, want = (o[0] for o in (grasp_order(*needle) if order is None else order))
    d = (needle[0][index] - tip) / STEP_MM
    return np.array([*d, _wrap_half_turn(want - yaw) / STEP_YAW], np.float32)


class ScriptedAgent(Agent):
    """Demonstrator bound to one environment (it reads the privileged state, not ``obs``);
    ``approach``: where it aligns (:data:`APPROACHES`)."""

    name = "scripted"
    supervision = "privileged"
    obs_mode = "state"

    def __init__(self, env=None, seed: int = 0, approach: str = "high") -> None:
        super().__init__(seed)
        if approach not in APPROACHES:
            raise ValueError(f"approach must be one of {', '.join(APPROACHES)}, got "
                             f"{approach!r}")
        self.env, self.approach = env, approach
        # For the needle pose last seen: its grasp_order() and plan()'s decisions per state.
        self._pose: tuple[bytes, tuple, dict] = (b"", (), {})

    def bind(self, env) -> None:
        self.env = env

    def _needle(self) -> tuple:
        scene = self.env.unwrapped.scene
        return (*scene.needle_world(), scene.needle.arc_length, scene.needle.wire_radius)

    def _needle_and_order(self) -> tuple[tuple, tuple, dict]:
        """The needle (:meth:`_needle`), its :func:`grasp_order` and the plan memo, kept while
        it lies still (``act``, ``offset`` and ``equally_good`` share them)."""
        needle = self._needle()
        pose = needle[0].tobytes()
        if self._pose[0] != pose:
            self._pose = (pose, grasp_order(*needle), {})
        return needle, *self._pose[1:]

    def act(self, obs=None) -> int:
        scene = self.env.unwrapped.scene
        needle, order, _ = self._needle_and_order()
        return plan(scene.tip, scene.yaw, scene.jaw_closed, scene.grasped, *needle, order=order,
                    approach=self.approach)

    def offset(self) -> np.ndarray:
        """The gripper–needle offset the first half of an episode turns on (:func:`offset`)."""
        scene = self.env.unwrapped.scene
        needle, order, _ = self._needle_and_order()
        return offset(np.asarray(scene.tip, float), float(scene.yaw), needle, order)

    def equally_good(self) -> list[int]:
        """The actions as good as :meth:`act`'s in the current state (:func:`equally_good`);
        just the action itself once the jaw is closed or the needle held."""
        scene = self.env.unwrapped.scene
        if scene.jaw_closed or scene.grasped:
            return [self.act()]
        needle, order, memo = self._needle_and_order()
        return equally_good(np.asarray(scene.tip, float), float(scene.yaw), needle, memo=memo,
                            approach=self.approach, order=order)


register_agent(name="scripted", build=lambda run: ScriptedAgent(seed=run.seed),
               entry=f"{__name__}:ScriptedAgent", supervision=ScriptedAgent.supervision,
               description="The scripted demonstrator: it plans from the simulator's needle pose "
                           "(the privileged state), and produces the protocols' "
                           "demonstrations.")
