"""What the camera gives the agent, by task version: the gripper in DSA channel 0 at reset,
pixels per 2 mm step, brightness, and the workspace's place in the view.

    python benchmarks/fidelity.py --versions 0,1 --seeds 5

Channel 0 is the 64 × 64 full view (the fast path's render, as agents see it). For each
reset seed of ``NeedlePick-Standard-vN``: the gripper mask's pixels and its width (columns
spanned), the mean channel-0 value on the gripper's and on the needle's pixels; then, over
the first ``--motion-seeds`` resets, the image motion of the tip (64-pixel units) for one 2 mm
step along x, y and z (median and minimum), and whether every corner of the workspace (the
tip and the wrist's top above it) lies in the view.

The ``authors`` row projects the authors' reset tips (``linhongbin/gym-np`` 3ce8e12b,
``gym_np/param/default.yaml``: x, y uniform over their workspace, 14 mm above the needle) with
their camera (pose from ``default.yaml`` and ``phantom_without_thread_rgb.yaml``; 68.75°
vertical FOV over 480 rows, of which their pipeline keeps a 384-pixel square, 57.4°, resized
to 64), in our frame: the needle region's centre at the origin, the camera on the +y side.
No image of theirs is rendered, so it has motion only (``docs/fidelity.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools

import gymnasium as gym
import numpy as np

import needlebench  # noqa: F401
from needlebench.tasks.actions import JAW_LENGTH_MM, STEP_MM, WORKSPACE_MM
from needlebench.tasks.camera import Camera
from needlebench.tasks.dsa import OUT, masks
from needlebench.tasks.scene import Scene
from needlebench.tasks.versions import V1

#: Their camera in our frame: as v1's, with the field of view of their square crop.
AUTHORS_CAMERA = dataclasses.replace(V1.camera, fov_deg=57.4)
#: Their workspace relative to the needle spawn box's centre (mm).
AUTHORS_WORKSPACE = ((-15.0, 25.0), (-29.0, 31.0), (-2.2, 28.8))
#: Their reset tips relative to the needle spawn box's centre (mm): x over their workspace
#: (-40..0) against the needle's -25, y over 36..96 against 65, 14 mm above the needle.
AUTHORS_RESET = ((-15.0, 25.0), (-29.0, 31.0), 14.0)


def _in_view(cam: Camera, box, above: float) -> float:
    """The share of a 1 mm grid of tip positions over ``box`` (mm) whose point ``above`` mm
    over the tip (0: the tip; 10: the hinge) projects into the view."""
    grid = np.array(list(itertools.product(*(np.arange(lo, hi + 1e-9, 1.0) for lo, hi in box))))
    uv = cam.project(grid + [0, 0, above])
    return float(np.mean(np.all((uv >= 0) & (uv <= 1), axis=1)))


def _motion(cam: Camera, tips: np.ndarray) -> dict[str, tuple[float, float]]:
    motion = {}
    for axis, name in enumerate("xyz"):
        step = np.zeros(3)
        step[axis] = STEP_MM
        moved = np.linalg.norm(cam.project(tips + step) - cam.project(tips), axis=1) * OUT
        motion[name] = (float(np.median(moved)), float(moved.min()))
    return motion


def authors(n: int) -> dict:
    rng = np.random.default_rng(0)
    (x0, x1), (y0, y1), z = AUTHORS_RESET
    tips = np.c_[rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), np.full(n, z)]
    scene = Scene(V1.gripper)
    cam = Camera(scene, OUT, AUTHORS_CAMERA)
    out = {"motion": _motion(cam, tips),
           "in_view": {dz: _in_view(cam, AUTHORS_WORKSPACE, dz) for dz in (0.0, JAW_LENGTH_MM)}}
    scene.close()
    return out


def measure(version: int, seeds: int, motion_seeds: int) -> dict:
    env = gym.make(f"NeedlePick-Standard-v{version}", obs_mode="dsa").unwrapped
    cam, spot = env.camera, env.spotlight
    px, width, grip_val, needle_val, tips = [], [], [], [], []
    for seed in range(seeds):
        env.reset(seed=seed)
        env.scene.show_plane(False)
        d_needle, d_gripper, needle = spot._view(lambda d: d, OUT)
        env.scene.show_plane(True)
        frame = cam.render(spot.mask_source == "sim", size=OUT)
        gmask = masks(frame.rgb, frame.segmentation, spot.mask_source)[1]
        px.append(int(gmask.sum()))
        cols = np.flatnonzero(gmask.any(0))
        width.append(int(cols[-1] - cols[0] + 1) if cols.size else 0)
        grip_val.append(float(d_gripper[gmask].mean()) if gmask.any() else float("nan"))
        needle_val.append(float(d_needle[needle].mean()) if needle.any() else float("nan"))
    for seed in range(motion_seeds):
        env.reset(seed=seed)
        tips.append(env.scene.tip.copy())
    motion = _motion(cam, np.array(tips))
    in_view = {dz: _in_view(cam, WORKSPACE_MM, dz) for dz in (0.0, JAW_LENGTH_MM)}
    env.close()
    return {"px": px, "width": width, "gripper": grip_val, "needle": needle_val,
            "motion": motion, "in_view": in_view, "levels_per_mm": cam.spec.levels_per_mm}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--versions", default="0,1")
    p.add_argument("--seeds", type=int, default=5, help="resets rendered")
    p.add_argument("--motion-seeds", type=int, default=500, help="resets projected")
    args = p.parse_args()
    print("| version | gripper px in channel 0 (mean, min; per seed) | width (columns) | channel 0 "
          "on gripper / needle | px per 2 mm step x, y, z (median, min) | workspace in view "
          "(tip, hinge) | depth levels/mm |")
    print("|---|---|---|---|---|---|---|")
    for v in (int(s) for s in args.versions.split(",")):
        m = measure(v, args.seeds, args.motion_seeds)
        motion = ", ".join(f"{a}: {med:.2f} ({lo:.2f})" for a, (med, lo) in m["motion"].items())
        print(f"| v{v} | {np.mean(m['px']):.0f}, {min(m['px'])}; {m['px']} | {m['width']} | "
              f"{np.nanmean(m['gripper']):.0f} / {np.nanmean(m['needle']):.0f} | {motion} | "
              f"{_shares(m['in_view'])} | {m['levels_per_mm']:.2f} |", flush=True)
    theirs = authors(args.motion_seeds)
    motion = ", ".join(f"{a}: {med:.2f} ({lo:.2f})" for a, (med, lo) in theirs["motion"].items())
    print(f"| authors (projected) | — | — | — | {motion} (their resets) | "
          f"{_shares(theirs['in_view'])} | 4.25 |")


def _shares(in_view: dict) -> str:
    return ", ".join(f"{share:.1%}" for share in in_view.values())


if __name__ == "__main__":
    main()
