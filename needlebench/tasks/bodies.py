"""The world's bodies built in a PyBullet client: the gripper, its shaft, a needle's shapes.

Every number given is in millimetres; :data:`SIM_PER_MM` simulator units per millimetre
(:mod:`.scene` says why).
"""

from __future__ import annotations

import numpy as np

from ._pybullet import p
from .actions import JAW_LENGTH_MM
from .needles import Needle
from .versions import SHAFT_GREY, GripperLook

SIM_PER_MM = 0.1  # simulator units per millimetre
TIME_STEP = 1.0 / 240.0
SUBSTEPS = 8  # physics steps per environment step
GRAVITY_MM = -9810.0  # mm / s^2

_JAW_THICK, _JAW_DEPTH = 1.0, 2.0  # mm, along the opening direction / the hinge axis
PLANE_HALF_MM = 100.0  # the plane is 200 × 200 mm, centred on the workspace

RED, GREEN, BLUE = (1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 1.0), (0.0, 0.0, 1.0, 1.0)


def mm(v):
    """Millimetres (scalar or sequence) to simulator units."""
    return np.asarray(v, dtype=float) * SIM_PER_MM


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2)))



def build_gripper(cid: int, look: GripperLook) -> tuple[int, float, float]:
    """The gripper body in client ``cid``, drawn as ``look``; returns it, its base's height
    above the tip and the shaft body's centre above its base (simulator units)."""
    jaw_half = mm([_JAW_THICK / 2, _JAW_DEPTH / 2, JAW_LENGTH_MM / 2])
    wrist_half = mm([2.0, 1.5, 2.0])
    hinge_z = mm(JAW_LENGTH_MM)
    wrist_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=wrist_half, physicsClientId=cid)
    # The wrist is drawn from the hinge up (the collision box's bottom face).
    wrist_vis = mm(look.wrist_mm) / 2
    wrist_at = [0, 0, wrist_vis[2] - wrist_half[2]]
    shapes, halves, radii, lengths = [p.GEOM_BOX], [wrist_vis], [0], [0]
    frames = [wrist_at]
    if look.shaft_in_mask:
        shapes, halves = shapes + [p.GEOM_CYLINDER], halves + [[0, 0, 0]]
        radii, lengths = radii + [mm(look.shaft_radius_mm)], lengths + [mm(look.shaft_length_mm)]
        frames.append(list(mm([0, 0, look.shaft_length_mm / 2]) + [0, 0, wrist_at[2] + wrist_vis[2]]))
    base_vis = p.createVisualShapeArray(
        shapeTypes=shapes, halfExtents=halves, radii=radii, lengths=lengths,
        rgbaColors=[BLUE] * len(shapes), visualFramePositions=frames, physicsClientId=cid,
    )
    # A jaw is drawn from its tip up (past the hinge, into the wrist, when it is longer
    # than the collision jaw), its inner face on the closing plane as the collision box's.
    jaw_vis_half = mm(look.jaw_mm) / 2
    jaw_col, jaw_vis = [], []
    for side in (1, -1):
        # Jaw box hangs below its hinge, offset to its side of the closing plane.
        frame = [side * jaw_half[0], 0, -jaw_half[2]]
        jaw_col.append(p.createCollisionShape(
            p.GEOM_BOX, halfExtents=jaw_half, collisionFramePosition=frame, physicsClientId=cid
        ))
        vis_frame = [side * jaw_vis_half[0], 0, jaw_vis_half[2] - 2 * jaw_half[2]]
        jaw_vis.append(p.createVisualShape(
            p.GEOM_BOX, halfExtents=jaw_vis_half, visualFramePosition=vis_frame,
            rgbaColor=BLUE, physicsClientId=cid,
        ))
    body = p.createMultiBody(
        baseMass=0,
        baseCollisionShapeIndex=wrist_col,
        baseVisualShapeIndex=base_vis,
        basePosition=[0, 0, hinge_z + wrist_half[2]],
        baseInertialFramePosition=[0, 0, 0],
        linkMasses=[0.05, 0.05],
        linkCollisionShapeIndices=jaw_col,
        linkVisualShapeIndices=jaw_vis,
        linkPositions=[[0, 0, -wrist_half[2]]] * 2,
        linkOrientations=[[0, 0, 0, 1]] * 2,
        linkInertialFramePositions=[[0, 0, -jaw_half[2]]] * 2,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2,
        linkParentIndices=[0, 0],
        linkJointTypes=[p.JOINT_REVOLUTE] * 2,
        linkJointAxis=[[0, -1, 0], [0, 1, 0]],
        physicsClientId=cid,
    )
    for j in (0, 1):
        p.changeDynamics(body, j, lateralFriction=1.5, physicsClientId=cid)
    # The shaft body's centre above the gripper's base (the top of the drawn wrist, then
    # half the shaft).
    return body, hinge_z + wrist_half[2], wrist_at[2] + wrist_vis[2] + mm(look.shaft_length_mm / 2)

def build_shaft(cid: int, look: GripperLook) -> int:
    """The shaft alone, drawn without collision in :data:`SHAFT_GREY`."""
    vis = p.createVisualShape(p.GEOM_CYLINDER, radius=mm(look.shaft_radius_mm),
                              length=mm(look.shaft_length_mm), rgbaColor=SHAFT_GREY,
                              physicsClientId=cid)
    return p.createMultiBody(0, -1, vis, basePosition=[0, 0, 0], physicsClientId=cid)


def needle_shapes(cid: int, needle: Needle) -> tuple[int, int]:
    """The needle's collision and visual shapes in client ``cid`` (capsules, or its mesh)."""
    kinds = [p.GEOM_CAPSULE] * len(needle.pieces)
    radii = [mm(pc.radius) for pc in needle.pieces]
    lengths = [mm(pc.length) for pc in needle.pieces]
    positions = [mm(pc.position) for pc in needle.pieces]
    orientations = [pc.quaternion for pc in needle.pieces]
    col = p.createCollisionShapeArray(
        shapeTypes=kinds, radii=radii, lengths=lengths, collisionFramePositions=positions,
        collisionFrameOrientations=orientations, physicsClientId=cid,
    )
    if needle.mesh_path:
        vis = p.createVisualShape(
            p.GEOM_MESH, fileName=needle.mesh_path, meshScale=[SIM_PER_MM] * 3,
            visualFramePosition=mm(needle.mesh_offset), rgbaColor=GREEN, physicsClientId=cid,
        )
    else:
        vis = p.createVisualShapeArray(
            shapeTypes=kinds, radii=radii, lengths=lengths, visualFramePositions=positions,
            visualFrameOrientations=orientations, rgbaColors=[GREEN] * len(kinds),
            physicsClientId=cid,
        )
    return col, vis
