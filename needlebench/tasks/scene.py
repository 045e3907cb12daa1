"""The PyBullet world: plane, gripper, needle and the grasp constraint.

Bullet is unstable at millimetre scale, so the world is simulated with ``SIM_PER_MM`` simulator
units per millimetre; every public number in this module's API is in millimetres and radians.
Each :class:`Scene` owns its own ``DIRECT`` client and passes ``physicsClientId`` on every call,
so several scenes live side by side in one process.

Gripper: a two-jaw tool tip resembling a dVRK PSM. Its pose (tip position and yaw about the
vertical) is kinematic; the two jaws are position-controlled revolute joints, each 10 mm long,
opening to 45° in all. The *tip* is the point between the jaw tips; the jaws open along the
gripper's local x axis. Its collision shapes are the same in every task version; how it is
drawn is the version's :class:`~needlebench.tasks.versions.GripperLook` (v1 draws the shaft as
a separate visual body, ``Scene.shaft``, outside the gripper's colour and label).

Grasping: when the jaw is commanded closed and both jaws touch the needle, the needle is
attached with a fixed constraint; opening the jaw releases it. The jaws do not collide with the
plane, so closing on the plane or on air grasps nothing.
"""

from __future__ import annotations

import numpy as np

from ._pybullet import p
from .actions import JAW_OPEN_RAD
from .bodies import (
    GRAVITY_MM,
    PLANE_HALF_MM,
    RED,
    SIM_PER_MM,
    SUBSTEPS,
    TIME_STEP,
    build_gripper,
    build_shaft,
    mm,
    needle_shapes,
    yaw_quat,
)
from .needles import Needle
from .versions import V0, GripperLook

_GRASP_TOLERANCE_MM = 0.1

class Scene:
    """A plane, a gripper and (after :meth:`place_needle`) a needle in one physics client."""

    def __init__(self, look: GripperLook = V0.gripper) -> None:
        self.look = look
        self.cid = p.connect(p.DIRECT)
        self._build()

    def _build(self) -> None:
        """Set up the world in the (empty) client: physics settings, plane and gripper."""
        cid = self.cid
        p.setGravity(0, 0, GRAVITY_MM * SIM_PER_MM, physicsClientId=cid)
        p.setTimeStep(TIME_STEP, physicsClientId=cid)
        p.setPhysicsEngineParameter(
            numSolverIterations=50, deterministicOverlappingPairs=1, physicsClientId=cid
        )
        half = mm([PLANE_HALF_MM, PLANE_HALF_MM, 1.0])
        # A body without a visual shape is drawn from its collision shape, so the collision
        # plane carries a tiny visual far below the scene instead (a box: quick to build).
        hidden = p.createVisualShape(p.GEOM_BOX, halfExtents=[1e-3] * 3,
                                     visualFramePosition=(0, 0, -50), rgbaColor=RED,
                                     physicsClientId=cid)
        self.plane = p.createMultiBody(
            0, p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid), hidden,
            basePosition=(0, 0, -half[2]), physicsClientId=cid,
        )
        # The plane's look is a separate body without collision, so renderers that do not need
        # the background (the fast spotlight) can move it out of view without touching physics.
        self.plane_visual = p.createMultiBody(
            0, -1, p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=RED,
                                       physicsClientId=cid),
            basePosition=(0, 0, -half[2]), physicsClientId=cid,
        )
        self._plane_z = -half[2]
        p.changeDynamics(self.plane, -1, lateralFriction=0.8, physicsClientId=cid)
        self.gripper, self._wrist_above_tip, self._shaft_above_base = build_gripper(
            cid, self.look)
        self.shaft = None if self.look.shaft_in_mask else build_shaft(cid, self.look)
        self.jaws = (0, 1)
        for link in (-1, *self.jaws):
            p.setCollisionFilterPair(self.gripper, self.plane, link, -1, 0, physicsClientId=cid)
        self.needle_body: int | None = None
        self.needle: Needle | None = None
        self._grasp: int | None = None
        self.tip = np.zeros(3)
        self.yaw = 0.0
        self.jaw_closed = False

    # ------------------------------------------------------------ construction

    # ------------------------------------------------------------ episode setup

    def place_needle(self, needle: Needle, xy: np.ndarray, yaw: float) -> None:
        """Rebuild the world with the needle resting flat at ``xy`` (mm) with ``yaw`` (rad).

        The world is built from scratch every episode (``resetSimulation``): Bullet carries
        contact caches, solver and broadphase state from step to step, so only a fresh world
        makes an episode depend on its seed alone, and it frees the bodies and shapes of the
        last episode (PyBullet never gives back the memory of a removed body).
        """
        cid = self.cid
        p.resetSimulation(physicsClientId=cid)
        self._build()
        col, vis = needle_shapes(self.cid, needle)
        self.needle = needle
        self.needle_body = p.createMultiBody(
            baseMass=0.01, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
            basePosition=mm([xy[0], xy[1], needle.wire_radius]), baseOrientation=yaw_quat(yaw),
            physicsClientId=cid,
        )
        p.changeDynamics(
            self.needle_body, -1, lateralFriction=0.8, spinningFriction=0.001,
            rollingFriction=0.0, linearDamping=0.5, angularDamping=0.5, physicsClientId=cid,
        )

    def place_gripper(self, tip: np.ndarray, yaw: float, jaw_closed: bool = False) -> None:
        self.tip = np.asarray(tip, dtype=float).copy()
        self.yaw = float(yaw)
        self.jaw_closed = jaw_closed
        self._set_base(self.tip, self.yaw)
        angle = 0.0 if jaw_closed else JAW_OPEN_RAD
        for j in self.jaws:
            p.resetJointState(self.gripper, j, angle, 0.0, physicsClientId=self.cid)
        self._drive_jaws()

    # ------------------------------------------------------------ control

    def _set_base(self, tip: np.ndarray, yaw: float) -> None:
        pos = mm(tip) + [0, 0, self._wrist_above_tip]
        p.resetBasePositionAndOrientation(self.gripper, pos, yaw_quat(yaw), physicsClientId=self.cid)
        if self.shaft is not None:
            p.resetBasePositionAndOrientation(self.shaft, pos + [0, 0, self._shaft_above_base],
                                              yaw_quat(yaw), physicsClientId=self.cid)

    def _drive_jaws(self) -> None:
        target = 0.0 if self.jaw_closed else JAW_OPEN_RAD
        for j in self.jaws:
            p.setJointMotorControl2(
                self.gripper, j, p.POSITION_CONTROL, targetPosition=target, force=200.0, positionGain=0.6,
                maxVelocity=15.0, physicsClientId=self.cid,
            )

    def set_jaw(self, closed: bool) -> None:
        self.jaw_closed = bool(closed)
        if not closed:
            self.release()
        self._drive_jaws()

    def move(self, tip: np.ndarray, yaw: float) -> None:
        """Drive the tip to ``tip``/``yaw`` over one environment step, then try to grasp."""
        start, start_yaw = self.tip, self.yaw
        tip = np.asarray(tip, dtype=float)
        for k in range(1, SUBSTEPS + 1):
            f = min(1.0, 2 * k / SUBSTEPS)  # arrive half-way through, then settle
            self._set_base(start + f * (tip - start), start_yaw + f * (yaw - start_yaw))
            p.stepSimulation(physicsClientId=self.cid)
        self.tip, self.yaw = tip.copy(), float(yaw)
        if self.jaw_closed and self._grasp is None and self._both_jaws_touch():
            self._attach()

    def _both_jaws_touch(self) -> bool:
        if self.needle_body is None:
            return False
        d = mm(_GRASP_TOLERANCE_MM)
        return all(
            p.getClosestPoints(self.gripper, self.needle_body, d, linkIndexA=j,
                               physicsClientId=self.cid)
            for j in self.jaws
        )

    def _attach(self) -> None:
        cid = self.cid
        gpos, gorn = p.getBasePositionAndOrientation(self.gripper, physicsClientId=cid)
        npos, norn = p.getBasePositionAndOrientation(self.needle_body, physicsClientId=cid)
        inv_pos, inv_orn = p.invertTransform(gpos, gorn)
        rel_pos, rel_orn = p.multiplyTransforms(inv_pos, inv_orn, npos, norn)
        self._grasp = p.createConstraint(
            self.gripper, -1, self.needle_body, -1, p.JOINT_FIXED, [0, 0, 0],
            parentFramePosition=rel_pos, childFramePosition=[0, 0, 0],
            parentFrameOrientation=rel_orn, physicsClientId=cid,
        )
        p.changeConstraint(self._grasp, maxForce=50.0, physicsClientId=cid)
        self._needle_collides(False)

    def release(self) -> None:
        if self._grasp is not None:
            p.removeConstraint(self._grasp, physicsClientId=self.cid)
            self._grasp = None
            self._needle_collides(True)

    def _needle_collides(self, enable: bool) -> None:
        for link in (-1, *self.jaws):
            p.setCollisionFilterPair(
                self.gripper, self.needle_body, link, -1, int(enable), physicsClientId=self.cid
            )

    def show_plane(self, visible: bool) -> None:
        """Show or hide the plane in renders (physics is unaffected)."""
        z = self._plane_z if visible else -1e4
        p.resetBasePositionAndOrientation(self.plane_visual, (0, 0, z), (0, 0, 0, 1),
                                          physicsClientId=self.cid)

    # ------------------------------------------------------------ read-out

    @property
    def grasped(self) -> bool:
        return self._grasp is not None

    def needle_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Needle frame position (mm) and quaternion (x, y, z, w)."""
        pos, orn = p.getBasePositionAndOrientation(self.needle_body, physicsClientId=self.cid)
        return np.asarray(pos) / SIM_PER_MM, np.asarray(orn)

    def needle_world(self) -> tuple[np.ndarray, np.ndarray]:
        """The needle's centreline points (mm) and unit tangents, in the world frame."""
        pos, orn = self.needle_pose()
        rot = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return self.needle.centreline @ rot.T + pos, self.needle.tangents @ rot.T

    def close(self) -> None:
        if self.cid is not None and p.isConnected(physicsClientId=self.cid):
            p.disconnect(physicsClientId=self.cid)
        self.cid = None
