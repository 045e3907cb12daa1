"""The fixed third-person RGB-D camera: rendering, depth linearisation, segmentation labels.

The camera's pose, field of view and depth code are the task version's
:class:`~needlebench.tasks.versions.CameraSpec`. v0 looks at the workspace centre from the −x
side (image rows run from far +x to near −x, columns from +y to −y); v1 from the +y side
(rows from far −y to near +y, columns from +x to −x).
Depth comes linearised from the z-buffer in millimetres and as uint8 by the version's code
(v0: near → 0 over 70–170 mm; v1: near → 255 over a 60 mm range).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._pybullet import p
from .scene import SIM_PER_MM, Scene
from .versions import V0, CameraSpec

#: The far clipping plane of every version: the bound of the ``depth_mm`` observation.
MAX_DEPTH_MM = 300.0

#: Segmentation labels (uint8) in ``Frame.segmentation``.
BACKGROUND, PLANE, NEEDLE, GRIPPER = 0, 1, 2, 3


@dataclass(frozen=True)
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_mm: np.ndarray  # (H, W) float32, metric distance along the optical axis
    segmentation: np.ndarray  # (H, W) uint8 labels


class Camera:
    """Renders a :class:`Scene` at ``size`` × ``size`` pixels with PyBullet's TinyRenderer."""

    def __init__(self, scene: Scene, size: int = 600, spec: CameraSpec = V0.camera) -> None:
        self.scene, self.spec = scene, spec
        self.size = int(size)
        cid = scene.cid
        self.view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[v * SIM_PER_MM for v in spec.target_mm],
            distance=spec.distance_mm * SIM_PER_MM, yaw=spec.yaw_deg, pitch=spec.pitch_deg,
            roll=0.0, upAxisIndex=2, physicsClientId=cid,
        )
        near, far = (v * SIM_PER_MM for v in spec.clip_mm)
        self.projection = p.computeProjectionMatrixFOV(
            fov=spec.fov_deg, aspect=1.0, nearVal=near, farVal=far, physicsClientId=cid
        )

    def depth_uint8(self, depth_mm: np.ndarray) -> np.ndarray:
        """Metric depth as the version's uint8 depth image."""
        return self.spec.depth_to_uint8(depth_mm)

    def project(self, points_mm: np.ndarray) -> np.ndarray:
        """World points (mm, ``(N, 3)``) to normalised image coordinates ``(N, 2)``: u along
        columns, v along rows, both 0..1 over the full view."""
        pts = np.c_[np.asarray(points_mm, float) * SIM_PER_MM, np.ones(len(points_mm))]
        view = np.asarray(self.view).reshape(4, 4).T
        proj = np.asarray(self.projection).reshape(4, 4).T
        clip = pts @ (proj @ view).T
        ndc = clip[:, :2] / clip[:, 3:4]
        return np.c_[(ndc[:, 0] + 1) / 2, (1 - ndc[:, 1]) / 2]

    def render(self, segmentation: bool = True, size: int | None = None,
               box: tuple[float, float, float, float] | None = None) -> Frame:
        """Render the full view, or only the sub-window ``box``, at ``size`` × ``size``.

        ``box`` is ``(u0, v0, u1, v1)`` in normalised image coordinates (u along columns, v
        along rows, both 0..1): an off-axis projection renders just that square of the full
        view, so a zoom costs no more than a small frame. Pixels are sampled at their centres.
        """
        scene = self.scene
        size = self.size if size is None else int(size)
        projection = self._sub_window(box or (0.0, 0.0, 1.0, 1.0), size)
        flags = 0 if segmentation else p.ER_NO_SEGMENTATION_MASK
        _, _, rgba, zbuf, seg = p.getCameraImage(
            size, size, self.view, projection, shadow=0, flags=flags,
            renderer=p.ER_TINY_RENDERER, physicsClientId=scene.cid,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(size, size, 4)[..., :3]
        near, far = self.spec.clip_mm
        z = np.asarray(zbuf, dtype=np.float32).reshape(size, size)
        depth = far * near / (far - (far - near) * z)
        labels = np.zeros((size, size), dtype=np.uint8)
        if segmentation:
            ids = np.asarray(seg, dtype=np.int64).reshape(size, size)
            labels[ids == scene.plane_visual] = PLANE
            labels[ids == scene.gripper] = GRIPPER
            if scene.needle_body is not None:
                labels[ids == scene.needle_body] = NEEDLE
        return Frame(rgb, depth.astype(np.float32), labels)

    def _sub_window(self, box: tuple[float, float, float, float], size: int) -> tuple[float, ...]:
        # TinyRenderer samples column i at the pixel's left edge and row i at its lower edge;
        # shifting the window by half a pixel puts every sample at its pixel's centre, so
        # renders of any size and sub-window line up with each other.
        half = (box[2] - box[0]) / (2 * size)
        u0, v0, u1, v1 = box[0] + half, box[1] - half, box[2] + half, box[3] - half
        x0, x1, y0, y1 = 2 * u0 - 1, 2 * u1 - 1, 1 - 2 * v1, 1 - 2 * v0
        window = np.array([
            [2 / (x1 - x0), 0, 0, -(x1 + x0) / (x1 - x0)],
            [0, 2 / (y1 - y0), 0, -(y1 + y0) / (y1 - y0)],
            [0, 0, 1, 0],
            [0, 0, 0, 1],
        ])
        full = np.asarray(self.projection).reshape(4, 4).T  # PyBullet stores column-major
        return tuple((window @ full).T.ravel())
