"""Dynamic Spotlight Adaptation (DSA) and the DreamerV2 baseline's mixed image.

DSA (paper, section "Dynamic Spotlight Adaptation") turns an RGB-D frame into a 64 × 64 × 3
uint8 image:

1. masks of the needle and the gripper, by colour segmentation of the RGB image
   (:func:`color_masks`) or from the simulator's segmentation (``mask_source="sim"``);
2. the zoom box B: a square centred on the needle mask's bounding box, side
   ``max(h, w) · (1 + margin)``; it is kept square by sliding it inside the image, and shrunk to
   the image when larger;
3. channel 0, the paper's I_m = f_rs(f_clip(B + ᵈI_g + ᵈI_n)): needle- and gripper-masked
   depth of the full view, resized to 64 × 64, plus B as a filled image of 255, clipped, so
   the box reads 255 over its whole area (the authors' code fills it the same way);
   channel 1: needle-masked depth inside B; channel 2: gripper-masked depth inside B (both
   resized to 64 × 64);
4. scalar rows of channel 0, written after the resize, as the authors' code does (whole rows,
   not broadcast over the image): row 0 the jaw (0 open, 255 closed), row 1 the FSM state
   (0..3 scaled to 0..255).

Depth is the uint8 depth of the camera (after depth noise, when the task adds any). Resizing is
nearest-neighbour, so every pixel is a depth the camera measured, never a blend of the object
with the zeroed background, and depth noise keeps its per-pixel statistics.

**Empty needle mask** (needle occluded or out of view): there is no box; channels 1 and 2 are
all zero, and channel 0 shows the masked gripper depth without a box (plus the scalar rows).

Two implementations that agree (tests check mask IoU and mean difference): :func:`dsa_exact`
segments a full frame and crops it (the paper's path); :class:`FastSpotlight` renders the full
view at low resolution without the plane and then renders only the zoom box at 64 × 64 with an
off-axis projection.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np

from .fsm import FSMState

if TYPE_CHECKING:
    from .camera import Camera, Frame

OUT = 64
ZOOM_MARGIN = 0.3
MASK_SOURCES = ("color", "sim")
N_FSM_STATES = len(FSMState)

#: Colour segmentation: a pixel belongs to the needle (green) or the gripper (blue) when that
#: channel is at least ``COLOR_MIN`` and exceeds both other channels by more than
#: ``COLOR_MARGIN`` (TinyRenderer shading darkens faces, so no fixed colour is assumed).
COLOR_MIN, COLOR_MARGIN = 60, 30

Box = tuple[float, float, float, float]  # u0, v0, u1, v1 in normalised image coordinates


def color_masks(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(needle, gripper) boolean masks of an RGB image."""
    r, g, b = (rgb[..., k].astype(np.int16) for k in range(3))
    needle = (g >= COLOR_MIN) & (g - r > COLOR_MARGIN) & (g - b > COLOR_MARGIN)
    gripper = (b >= COLOR_MIN) & (b - r > COLOR_MARGIN) & (b - g > COLOR_MARGIN)
    return needle, gripper


def masks(rgb: np.ndarray, segmentation: np.ndarray | None, source: str):
    if source == "sim":
        from .camera import GRIPPER, NEEDLE  # the renderer's ids (imports PyBullet)

        return segmentation == NEEDLE, segmentation == GRIPPER
    return color_masks(rgb)


def zoom_box(needle: np.ndarray, margin: float = ZOOM_MARGIN) -> Box | None:
    """The square zoom box around the needle mask, or ``None`` when the mask is empty."""
    rows, cols = np.flatnonzero(needle.any(1)), np.flatnonzero(needle.any(0))
    if rows.size == 0:
        return None
    h, w = needle.shape
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    side = min(1.0, max((r1 - r0) / h, (c1 - c0) / w) * (1.0 + margin))
    u0 = float(np.clip((c0 + c1) / (2 * w) - side / 2, 0.0, 1.0 - side))
    v0 = float(np.clip((r0 + r1) / (2 * h) - side / 2, 0.0, 1.0 - side))
    return (u0, v0, u0 + side, v0 + side)


def resize_nearest(img: np.ndarray, box: Box = (0.0, 0.0, 1.0, 1.0), out: int = OUT) -> np.ndarray:
    """Sample ``img`` inside ``box`` at the centres of an ``out`` × ``out`` grid (crop + resize).

    Sampling at continuous positions, not at a crop rounded to whole pixels, keeps this
    aligned with a render of the same box.
    """
    h, w = img.shape[:2]
    u0, v0, u1, v1 = box
    grid = (np.arange(out) + 0.5) / out
    rows = np.minimum(((v0 + grid * (v1 - v0)) * h).astype(int), h - 1)
    cols = np.minimum(((u0 + grid * (u1 - u0)) * w).astype(int), w - 1)
    return img[rows][:, cols]


def _finish(full: np.ndarray, needle_zoom: np.ndarray, gripper_zoom: np.ndarray, box: Box | None,
            jaw_closed: bool, fsm_state: int) -> np.ndarray:
    """Stack the channels, fill the box into channel 0 and write the scalar rows."""
    out = np.stack([full, needle_zoom, gripper_zoom], axis=-1).astype(np.uint8)
    if box is not None:  # clip(B + depth) with B = 255 inside the box
        c0, r0 = (int(np.floor(x * OUT)) for x in box[:2])
        c1, r1 = (min(OUT - 1, int(np.ceil(x * OUT)) - 1) for x in box[2:])
        out[r0:r1 + 1, c0:c1 + 1, 0] = 255
    out[0, :, 0] = 255 if jaw_closed else 0
    out[1, :, 0] = int(round(255 * int(fsm_state) / (N_FSM_STATES - 1)))
    return out


def read_scalars(image: np.ndarray) -> tuple[bool, int]:
    """(jaw closed, FSM state) back from a DSA image's scalar rows (see :func:`_finish`)."""
    return bool(image[0, 0, 0] > 127), round(int(image[1, 0, 0]) * (N_FSM_STATES - 1) / 255)


def dsa_exact(rgb: np.ndarray, depth: np.ndarray, segmentation: np.ndarray | None,
              jaw_closed: bool, fsm_state: int, margin: float = ZOOM_MARGIN,
              mask_source: str = "color") -> np.ndarray:
    """The paper's DSA from one full frame (``depth``: uint8, ``(H, W)`` or ``(H, W, 1)``)."""
    depth = depth.reshape(depth.shape[:2])
    needle, gripper = masks(rgb, segmentation, mask_source)
    d_needle = np.where(needle, depth, 0)
    d_gripper = np.where(gripper, depth, 0)
    box = zoom_box(needle, margin)
    full = resize_nearest(np.maximum(d_needle, d_gripper))
    if box is None:
        zn = zg = np.zeros((OUT, OUT), np.uint8)
    else:
        zn, zg = resize_nearest(d_needle, box), resize_nearest(d_gripper, box)
    return _finish(full, zn, zg, box, jaw_closed, fsm_state)


class FastSpotlight:
    """DSA by rendering: a low-resolution full view, then the zoom box alone at 64 × 64.

    The plane is hidden while rendering (it is masked out of every channel anyway); ``noise``
    maps a uint8 depth image to its noisy version, so depth noise acts on what is rendered.
    """

    def __init__(self, camera: Camera, margin: float = ZOOM_MARGIN, mask_source: str = "color",
                 full_size: int = 64, probe_size: int = 160) -> None:
        self.camera, self.margin, self.mask_source = camera, margin, mask_source
        self.full_size, self.probe_size = full_size, probe_size

    def _view(self, noise, size: int, box: Box | None = None):
        frame: Frame = self.camera.render(self.mask_source == "sim", size=size, box=box)
        depth = noise(self.camera.depth_uint8(frame.depth_mm))
        needle, gripper = masks(frame.rgb, frame.segmentation, self.mask_source)
        return np.where(needle, depth, 0), np.where(gripper, depth, 0), needle

    def _needle_box(self, coarse: np.ndarray) -> Box | None:
        """The zoom box, located precisely.

        A thin wire is only partly visible in the low-resolution full view, so the needle's
        bounding box is measured again in a probe render of its neighbourhood; when the needle
        touches the probe's border the probe grows and looks again.
        """
        rough = zoom_box(coarse, 0.6)
        if rough is None:
            return None
        side = rough[2] - rough[0] + 6.0 / coarse.shape[0]
        cu, cv = (rough[0] + rough[2]) / 2, (rough[1] + rough[3]) / 2
        for _ in range(4):
            side = min(1.0, side)
            u0 = float(np.clip(cu - side / 2, 0.0, 1.0 - side))
            v0 = float(np.clip(cv - side / 2, 0.0, 1.0 - side))
            frame = self.camera.render(self.mask_source == "sim", size=self.probe_size,
                                       box=(u0, v0, u0 + side, v0 + side))
            near = masks(frame.rgb, frame.segmentation, self.mask_source)[0]
            rows, cols = np.flatnonzero(near.any(1)), np.flatnonzero(near.any(0))
            if rows.size == 0:
                return None
            n = self.probe_size
            touches = rows[0] == 0 or cols[0] == 0 or rows[-1] == n - 1 or cols[-1] == n - 1
            if not touches or side >= 1.0:
                break
            side *= 1.6
        px = side / n  # normalised size of one probe pixel
        r0, r1 = v0 + rows[0] * px, v0 + (rows[-1] + 1) * px
        c0, c1 = u0 + cols[0] * px, u0 + (cols[-1] + 1) * px
        half = min(1.0, max(r1 - r0, c1 - c0) * (1.0 + self.margin)) / 2
        bu = float(np.clip((c0 + c1) / 2 - half, 0.0, 1.0 - 2 * half))
        bv = float(np.clip((r0 + r1) / 2 - half, 0.0, 1.0 - 2 * half))
        return (bu, bv, bu + 2 * half, bv + 2 * half)

    def __call__(self, noise: Callable[[np.ndarray], np.ndarray], jaw_closed: bool,
                 fsm_state: int) -> np.ndarray:
        scene = self.camera.scene
        scene.show_plane(False)
        try:
            d_needle, d_gripper, needle = self._view(noise, self.full_size)
            box = self._needle_box(needle)
            full = resize_nearest(np.maximum(d_needle, d_gripper))
            if box is None:
                zn = zg = np.zeros((OUT, OUT), np.uint8)
            else:
                zn, zg, _ = self._view(noise, OUT, box)
        finally:
            scene.show_plane(True)
        return _finish(full, zn, zg, box, jaw_closed, fsm_state)


#: Mixed image weights for the red and blue channels (the paper gives no numbers).
MIXED_RED, MIXED_BLUE = 0.5, 0.5


def mixed_image(rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """DreamerV2 baseline image: (w_r·R + w_b·B, B, depth), area-resized to 64 × 64 × 3."""
    import cv2

    depth = depth.reshape(depth.shape[:2])
    rgbf = rgb.astype(np.float32)
    mix = MIXED_RED * rgbf[..., 0] + MIXED_BLUE * rgbf[..., 2]
    img = np.stack([mix, rgbf[..., 2], depth.astype(np.float32)], axis=-1)
    if img.shape[0] != OUT:
        img = cv2.resize(img, (OUT, OUT), interpolation=cv2.INTER_AREA)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
