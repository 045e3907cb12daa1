"""What the camera gives the agent, by task version: the gripper in DSA channel 0 at reset,
pixels per 2 mm step, brightness, and the workspace's place in the view.

    python benchmarks/fidelity.py --versions 0,1 --seeds 5

Channel 0 is the 64 × 64 full view (the fast path's render, as agents see it). For each
reset seed of ``NeedlePick-Standard-vN``: the gripper mask's pixels and its width (columns
spanned), the mean channel-0 value on the gripper's and on the needle's pixels; then, over the
same resets, the image motion of the tip (64-pixel units) for one 2 mm step along x, y and z
(median and minimum), and whether every corner of the workspace (the tip and the wrist's top
above it) lies in the view.
"""

from __future__ import annotations

import argparse
import itertools

import gymnasium as gym
import numpy as np

import needlebench  # noqa: F401
from needlebench.tasks.actions import JAW_LENGTH_MM, STEP_MM, WORKSPACE_MM
from needlebench.tasks.dsa import OUT, masks


def measure(version: int, seeds: int) -> dict:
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
        tips.append(env.scene.tip.copy())
    motion = {}
    for axis, name in enumerate("xyz"):
        step = np.zeros(3)
        step[axis] = STEP_MM
        tips_a = np.array(tips)
        moved = np.linalg.norm(cam.project(tips_a + step) - cam.project(tips_a), axis=1) * OUT
        motion[name] = (float(np.median(moved)), float(moved.min()))
    wrist_top = JAW_LENGTH_MM + env.scene.look.wrist_mm[2]
    corners = np.array([[x, y, z + dz] for x, y, z in itertools.product(*WORKSPACE_MM)
                        for dz in (0.0, wrist_top)])
    uv = cam.project(corners)
    env.close()
    return {"px": px, "width": width, "gripper": grip_val, "needle": needle_val,
            "motion": motion, "in_view": bool(np.all((uv >= 0) & (uv <= 1))),
            "uv_range": (uv.min(0).round(2).tolist(), uv.max(0).round(2).tolist()),
            "levels_per_mm": cam.spec.levels_per_mm}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--versions", default="0,1")
    p.add_argument("--seeds", type=int, default=5)
    args = p.parse_args()
    print("| version | gripper px in channel 0 (mean, min; per seed) | width (columns) | channel 0 "
          "on gripper / needle | px per 2 mm step x, y, z (median, min) | workspace in view "
          "| depth levels/mm |")
    print("|---|---|---|---|---|---|---|")
    for v in (int(s) for s in args.versions.split(",")):
        m = measure(v, args.seeds)
        motion = ", ".join(f"{a}: {med:.2f} ({lo:.2f})" for a, (med, lo) in m["motion"].items())
        print(f"| v{v} | {np.mean(m['px']):.0f}, {min(m['px'])}; {m['px']} | {m['width']} | "
              f"{np.nanmean(m['gripper']):.0f} / {np.nanmean(m['needle']):.0f} | {motion} | "
              f"{m['in_view']} {m['uv_range']} | {m['levels_per_mm']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
