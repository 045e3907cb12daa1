"""What the camera gives the agent, by task version: every number of ``docs/fidelity.md``.

    python benchmarks/fidelity.py [--json docs/data/fidelity.json]   # about a minute

For ``NeedlePick-Standard-v0`` and ``-v1``:

- ``resets``: at resets 0..``--resets``-1, the gripper in the 64 × 64 full view that DSA
  channel 0 is built from (rendered as the fast path renders it, the plane hidden): its pixels,
  width (columns), mean uint8 depth against the needle's, and its pixels at 255 (the zoom box's
  own fill value, so where they merge with the box);
- ``motion``: over ``--motion-resets`` reset tips, the image motion (64-pixel units) and the
  uint8 depth change of the tip for one ``STEP_MM`` step along x, y and z (median, minimum);
- ``in_view``: the share of a ``GRID_MM`` grid of tip positions over the workspace whose tip (and
  hinge, a jaw length above it) lies in the view;
- ``depth_extent``: the depth (mm along the optical axis) of the gripper's visible pixels with
  the tip at the workspace's corners, and of the large needle at its region's corners;
- ``episodes``: the scripted demonstrator's episodes on reset seeds 0..``--episodes``-1 with
  DSA observations: steps whose needle mask is empty (no zoom box), and the order of its moves.

``authors`` holds what was read in the authors' public code (``SOURCES``) and what follows
from it: their reset tips projected through their camera in our frame (no image of theirs is
rendered), and the direction of the centre of the square their pipeline crops.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import time
from collections import Counter
from pathlib import Path

import gymnasium as gym
import numpy as np

import needlebench  # noqa: F401  (registers the tasks)
from needlebench.agents.scripted import ScriptedAgent
from needlebench.rollout import rollout
from needlebench.tasks import needle_pick
from needlebench.tasks.actions import ACTION_NAMES, JAW_LENGTH_MM, STEP_MM, WORKSPACE_MM
from needlebench.tasks.camera import GRIPPER, NEEDLE, Camera
from needlebench.tasks.dsa import OUT, color_masks
from needlebench.tasks.scene import SIM_PER_MM, Scene
from needlebench.tasks.versions import V1, VERSIONS

#: Read in the authors' code: ``linhongbin/gym-np`` (GNP) and its submodule
#: ``collaborative-robotics/surgical_robotics_challenge`` (SRC), at these commits.
SOURCES = {"GNP": ("linhongbin/gym-np", "3ce8e12b"),
           "SRC": ("collaborative-robotics/surgical_robotics_challenge", "fb9c15bb"),
           "AMBF": ("WPI-AIM/ambf", "3a06b2f")}
AUTHORS = {
    "image_px": (640, 480),  # GNP world_stereo_modified.yaml
    "vfov_rad": 1.2,
    "camera_height_mm": 32.5, "camera_pitch_deg": 30.7,  # GNP default.yaml, CameraFrame
    "camera_distance_mm": 74.4,  # from the needle spawn box's centre
    "crop_rows": 0.8, "crop_cols": 0.92,  # GNP suture_env.py: top rows, left columns, then
    "crop_px": 384,  # the central square of that, resized to 64
    "start_above_needle_mm": 14.0,  # GNP default.yaml
    "pregrasp_above_mm": 5.0,  # their oracle aligns x, y here, descends, then turns yaw
    "depth_span_mm": 60.0,  # GNP common.py: z clipped to [-0.2, 0.4] units of 100 mm
    "jaw_mm": (4.8, 12.2, 3.15), "jaws_closed_mm": 4.0, "jaw_tip_beyond_pivot_mm": 9.76,
    "wrist_mm": (13.0, 6.3, 8.0), "shaft_diameter_mm": 8.46,  # SRC ADF/high_res STL files
    #: Their workspace and reset tips relative to the needle spawn box's centre (mm).
    "workspace_mm": ((-15.0, 25.0), (-29.0, 31.0), (-2.2, 28.8)),
}
GRID_MM = 1.0  # the spacing of the tip positions ``in_view`` counts
PHASES = {"x-": "x", "x+": "x", "y-": "y", "y+": "y", "yaw-": "yaw", "yaw+": "yaw",
          "z-": "down", "z+": "up", "toggle_jaw": "jaw"}
ORDER = ("x", "y", "yaw", "down", "jaw", "up")


def crop_direction() -> dict:
    """The authors' crop: its field of view and where its centre looks, off their axis."""
    w, h = AUTHORS["image_px"]
    focal = (h / 2) / np.tan(AUTHORS["vfov_rad"] / 2)
    rows, cols, side = h * AUTHORS["crop_rows"], w * AUTHORS["crop_cols"], AUTHORS["crop_px"]
    centre = (cols / 2, rows - side / 2)  # the central square of the kept columns, its rows
    up = np.degrees(np.arctan((h / 2 - centre[1]) / focal))
    return {"fov_deg": float(np.degrees(2 * np.arctan(side / 2 / focal))),
            "side_deg": float(np.degrees(np.arctan((w / 2 - centre[0]) / focal))),
            "down_deg": float(AUTHORS["camera_pitch_deg"] - up)}


def depth_mm(cam: Camera, points: np.ndarray) -> np.ndarray:
    """Distance along the optical axis of world points (mm)."""
    view = np.asarray(cam.view).reshape(4, 4).T
    eye = np.c_[points * SIM_PER_MM, np.ones(len(points))] @ view.T
    return -eye[:, 2] / SIM_PER_MM


def pose(cam: Camera) -> dict:
    """Where the camera is (mm), the unit vector it looks along, and how far down it looks."""
    inverse = np.linalg.inv(np.asarray(cam.view).reshape(4, 4).T)
    forward = -inverse[:3, 2] / np.linalg.norm(inverse[:3, 2])
    return {"eye_mm": (inverse[:3, 3] / SIM_PER_MM).tolist(), "forward": forward.tolist(),
            "down_deg": float(np.degrees(np.arcsin(-forward[2])))}


def motion(cam: Camera, tips: np.ndarray) -> dict:
    out = {}
    for axis, name in enumerate("xyz"):
        step = np.zeros(3)
        step[axis] = STEP_MM
        px = np.linalg.norm(cam.project(tips + step) - cam.project(tips), axis=1) * OUT
        levels = np.abs(depth_mm(cam, tips + step) - depth_mm(cam, tips)) * cam.spec.levels_per_mm
        out[name] = {"px_median": float(np.median(px)), "px_min": float(px.min()),
                     "levels_median": float(np.median(levels))}
    return out


def in_view(cam: Camera, box) -> dict:
    axes = (np.arange(lo, hi + 1e-9, GRID_MM) for lo, hi in box)
    grid = np.array(list(itertools.product(*axes)))
    shares = {}
    for name, above in (("tip", 0.0), ("hinge", JAW_LENGTH_MM)):
        uv = cam.project(grid + [0, 0, above])
        shares[name] = float(np.mean(np.all((uv >= 0) & (uv <= 1), axis=1)))
    return shares


def resets(env, n: int) -> dict:
    """The gripper in the 64 × 64 full view at resets 0..n-1 (the plane hidden)."""
    base = env.unwrapped
    rows = []
    for seed in range(n):
        env.reset(seed=seed)
        base.scene.show_plane(False)
        frame = base.camera.render(False, size=OUT)
        base.scene.show_plane(True)
        depth = base.camera.depth_uint8(frame.depth_mm)
        needle, gripper = color_masks(frame.rgb)
        cols = np.flatnonzero(gripper.any(0))
        rows.append({"seed": seed, "px": int(gripper.sum()),
                     "width": int(cols[-1] - cols[0] + 1) if cols.size else 0,
                     "gripper_mean": float(depth[gripper].mean()) if gripper.any() else None,
                     "needle_mean": float(depth[needle].mean()) if needle.any() else None,
                     "at_255": int((depth[gripper] == 255).sum())})
    return {"per_seed": rows}


def depth_extent(version: int, size: int = 400) -> dict:
    """Gripper depth at the workspace's corners (five yaws), large needle at its region's."""
    env = needle_pick.NeedlePickEnv(needle="large", version=version, image_size=size)
    env.reset(seed=0)
    gripper, needle = [], []
    for corner in itertools.product(*WORKSPACE_MM):
        for yaw in np.radians([-90, -45, 0, 45, 90]):
            env.reset(seed=0, options={"gripper_pose": (*corner, yaw)})
            frame = env.camera.render(True)
            gripper.append(frame.depth_mm[frame.segmentation == GRIPPER])
    far = (WORKSPACE_MM[0, 1], WORKSPACE_MM[1, 0], WORKSPACE_MM[2, 1], 0.0)  # behind, up
    for corner in itertools.product(*needle_pick.NEEDLE_REGION_MM):
        for yaw in np.radians([0, 45, 90, 135]):
            env.reset(seed=0, options={"needle_pose": (*corner, yaw), "gripper_pose": far})
            frame = env.camera.render(True)
            needle.append(frame.depth_mm[frame.segmentation == NEEDLE])
    env.close()
    g, nd = np.concatenate(gripper), np.concatenate(needle)
    return {"gripper_mm": [float(g.min()), float(g.max())],
            "needle_mm": [float(nd.min()), float(nd.max())]}


def episodes(version: int, n: int) -> dict:
    """The demonstrator on seeds 0..n-1 with DSA: empty-needle-mask steps, move order."""
    env = gym.make(f"NeedlePick-Standard-v{version}", obs_mode="dsa")
    spot = env.unwrapped.spotlight
    boxes: list = []
    find = spot._needle_box
    spot._needle_box = lambda coarse: boxes.append(find(coarse)) or boxes[-1]
    agent, patterns, align_z, steps, hidden, success = ScriptedAgent(env), Counter(), [], 0, 0, 0

    for seed in range(n):
        actions = []

        def act(obs, actions=actions) -> int:
            a = agent.act()
            if PHASES[ACTION_NAMES[a]] in ("x", "y", "yaw"):
                align_z.append(float(env.unwrapped.scene.tip[2]))
            actions.append(PHASES[ACTION_NAMES[a]])
            return a

        boxes.clear()
        episode, _ = rollout(env, act, seed)
        steps += episode["length"]
        hidden += sum(b is None for b in boxes[1:])  # the steps' observations, not the reset's
        success += episode["success"]
        patterns[" ".join(k for k, _ in itertools.groupby(actions))] += 1
    env.close()
    ordered = sum(c for p, c in patterns.items()
                  if [ORDER.index(k) for k in p.split()] == sorted(ORDER.index(k) for k in p.split()))
    return {"episodes": n, "success": success, "steps": steps, "hidden_steps": hidden,
            "in_order": ordered, "patterns": dict(patterns.most_common()),
            "align_height_mm": [min(align_z), max(align_z)]}


def authors(n: int) -> dict:
    crop = crop_direction()
    cam = Camera(Scene(V1.gripper), OUT, dataclasses.replace(V1.camera, fov_deg=crop["fov_deg"]))
    rng = np.random.default_rng(0)
    (x0, x1), (y0, y1), _ = AUTHORS["workspace_mm"]
    tips = np.c_[rng.uniform(x0, x1, n), rng.uniform(y0, y1, n),
                 np.full(n, AUTHORS["start_above_needle_mm"])]
    out = {"read": AUTHORS, "sources": SOURCES, "crop": crop, "motion": motion(cam, tips),
           "in_view": in_view(cam, AUTHORS["workspace_mm"]),
           "levels_per_mm": 255.0 / AUTHORS["depth_span_mm"]}
    cam.scene.close()
    return out


def measure(version: int, args) -> dict:
    env = gym.make(f"NeedlePick-Standard-v{version}", obs_mode="dsa")
    cam = env.unwrapped.camera
    out = {"camera": dataclasses.asdict(cam.spec), "pose": pose(cam), "gripper": dataclasses.asdict(
        VERSIONS[version].gripper), "levels_per_mm": cam.spec.levels_per_mm,
        "resets": resets(env, args.resets)}
    tips = []
    for seed in range(args.motion_resets):
        env.reset(seed=seed)
        tips.append(env.unwrapped.scene.tip.copy())
    out["motion"], out["in_view"] = motion(cam, np.array(tips)), in_view(cam, WORKSPACE_MM)
    env.close()
    out["depth_extent"] = depth_extent(version)
    out["episodes"] = episodes(version, args.episodes)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--resets", type=int, default=50, help="resets rendered")
    p.add_argument("--motion-resets", type=int, default=500, help="reset tips projected")
    p.add_argument("--episodes", type=int, default=40, help="demonstrator episodes")
    p.add_argument("--json", type=Path, default=None, help="write the results here")
    args = p.parse_args()
    t0 = time.perf_counter()
    result = {"command": "python benchmarks/fidelity.py", "settings": {
        k: getattr(args, k) for k in ("resets", "motion_resets", "episodes")} | {
        "grid_mm": GRID_MM, "step_mm": STEP_MM},
        "start_height_mm": list(needle_pick.START_HEIGHT_MM),
        "versions": {f"v{v}": measure(v, args) for v in sorted(VERSIONS)},
        "authors": authors(args.motion_resets)}
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    text = json.dumps(result, indent=1)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    print(text if not args.json else f"{args.json} in {result['wall_s']} s")


if __name__ == "__main__":
    main()
