"""The task versions: what the camera sees of the scene, by task version (``-v0``, ``-v1``).

Only observations change between versions (Gymnasium's rule: changed observations are a new
version). Actions, workspace, physics (every collision shape), FSM, rewards, horizon, needles
and noise levels are the same in every version, so the ``state`` observation and the
demonstrator's episodes are identical.

- **v0**: the first scene. A thin tool tip (jaws 1 × 2 × 10 mm, wrist 4 × 3 × 4 mm) with a
  4 mm shaft in the gripper's colour (so in its mask), a camera 120 mm away, 55° down, 45°
  field of view, and depth encoded near = dark over 70–170 mm (2.55 levels per mm).
- **v1**: the gripper as the authors' camera sees it (``docs/fidelity.md`` gives each value's
  source in their simulator): jaws and wrist drawn at the dVRK tool's size, the shaft drawn in
  a grey the colour masks ignore and outside the simulator's gripper label, the camera placed
  as theirs (on the +y side, 32.5 mm above the plane and 67 mm from the needle region's centre,
  looking along −y, so x runs across the image and y is the foreshortened axis), and depth
  encoded near = bright over 43–103 mm (4.25 levels per mm; nearer reads 255).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraSpec:
    """The fixed camera: PyBullet yaw/pitch view of ``target_mm`` and the uint8 depth code."""

    target_mm: tuple[float, float, float]
    distance_mm: float
    yaw_deg: float
    pitch_deg: float
    fov_deg: float  # vertical (= horizontal: the image is square)
    clip_mm: tuple[float, float]  # projection near/far planes
    depth_range_mm: tuple[float, float]  # uint8 depth spans this distance range, clipped
    near_bright: bool  # True: the near end of the range reads 255; False: it reads 0

    def depth_to_uint8(self, depth_mm: np.ndarray) -> np.ndarray:
        near, far = self.depth_range_mm
        scaled = (depth_mm - near) * (255.0 / (far - near))
        if self.near_bright:
            scaled = 255.0 - scaled
        return np.clip(np.rint(scaled), 0, 255).astype(np.uint8)

    @property
    def levels_per_mm(self) -> float:
        return 255.0 / (self.depth_range_mm[1] - self.depth_range_mm[0])


@dataclass(frozen=True)
class GripperLook:
    """How the gripper is drawn (mm). Collision shapes never change with the version."""

    jaw_mm: tuple[float, float, float]  # one jaw: along the opening, along the hinge, length
    wrist_mm: tuple[float, float, float]  # box: x, y (the hinge axis), z (up)
    shaft_radius_mm: float
    shaft_length_mm: float
    shaft_in_mask: bool  # v0: the shaft is in the gripper's colour and body (so in its masks)


#: The shaft's colour when it is outside the masks: grey, neither green- nor blue-dominant.
SHAFT_GREY = (0.55, 0.55, 0.55, 1.0)


@dataclass(frozen=True)
class TaskVersion:
    number: int
    camera: CameraSpec
    gripper: GripperLook


V0 = TaskVersion(
    0,
    CameraSpec(target_mm=(0.0, 0.0, 5.0), distance_mm=120.0, yaw_deg=-90.0, pitch_deg=-55.0,
               fov_deg=45.0, clip_mm=(30.0, 300.0), depth_range_mm=(70.0, 170.0),
               near_bright=False),
    GripperLook(jaw_mm=(1.0, 2.0, 10.0), wrist_mm=(4.0, 3.0, 4.0), shaft_radius_mm=2.0,
                shaft_length_mm=30.0, shaft_in_mask=True),
)
V1 = TaskVersion(
    1,
    CameraSpec(target_mm=(0.0, -10.0, 0.0), distance_mm=83.5, yaw_deg=180.0, pitch_deg=-22.9,
               fov_deg=55.0, clip_mm=(20.0, 300.0), depth_range_mm=(43.0, 103.0),
               near_bright=True),
    GripperLook(jaw_mm=(2.0, 4.8, 12.2), wrist_mm=(8.0, 6.3, 13.0), shaft_radius_mm=4.23,
                shaft_length_mm=30.0, shaft_in_mask=False),
)
VERSIONS: dict[int, TaskVersion] = {v.number: v for v in (V0, V1)}


def get_version(version: int) -> TaskVersion:
    if isinstance(version, bool) or version not in VERSIONS:
        raise ValueError(f"unknown task version {version!r}; choose one of "
                         f"{', '.join(map(str, VERSIONS))}")
    return VERSIONS[version]
