"""Render the site's images: every needle family's camera and DSA strips and animation, and
the DSA pipeline.

    PYTHONPATH=. python docs/render_images.py            # all of them (a few minutes)
    PYTHONPATH=. python docs/render_images.py --only dsa  # the pipeline pictures only

Writes ``docs/images/tasks/<needle>-camera.png`` and ``<needle>-dsa.png`` (the scripted
demonstrator's episode on the newest version's task, seed 0, four key frames:
``needlebench.render.render_episode``), ``<needle>.gif`` (the same episode, every step, the
camera at ``SIZE`` pixels; the task pages open with it), ``docs/images/dsa/*.png`` (one frame of the standard
needle, step by step through ``needlebench.tasks.dsa``) and ``docs/images/fidelity.png`` (v0
beside v1 at three resets: camera, DSA channels 0, 1 and 2). The images are committed;
``docs/gen_pages.py`` links them and the build fails (``mkdocs build --strict``) when a needle
family has none.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

HERE = Path(__file__).resolve().parent
IMAGES = HERE / "images"
SIZE = 160  # pixels per panel: small files


def family_tasks() -> dict[str, str]:
    """needle -> its noise-free task id in the newest version (the families' pages)."""
    from needlebench.tasks.registry import TASKS, version_of
    from needlebench.tasks.versions import VERSIONS

    newest = max(VERSIONS)
    out: dict[str, str] = {}
    for task, kwargs in TASKS.items():
        if (not task.startswith("NeedlePick-v") and not kwargs.get("depth_noise")
                and version_of(task) == newest):
            out.setdefault(kwargs["needle"], task)
    return out


def tasks() -> None:
    from needlebench.render import render_episode

    folder = IMAGES / "tasks"
    folder.mkdir(parents=True, exist_ok=True)
    for needle, task in family_tasks().items():
        for mode, name in (("rgb", "camera"), ("dsa", "dsa")):
            print(render_episode(task, folder / f"{needle}-{name}.png", seed=0, size=SIZE,
                                 obs_mode=mode))


def gifs(limit_kb: int = 300) -> None:
    """Every needle family's animation: the scripted episode's camera frames as a GIF."""
    from needlebench.render import render_episode

    folder = IMAGES / "tasks"
    folder.mkdir(parents=True, exist_ok=True)
    for needle, task in family_tasks().items():
        out = folder / f"{needle}.gif"
        print(render_episode(task, out, seed=0, size=SIZE, obs_mode="rgb"))
        if out.stat().st_size > limit_kb * 1024:
            raise SystemExit(f"{out} is over {limit_kb} KB")


def _save(array: np.ndarray, name: str) -> None:
    img = Image.fromarray(array)
    if img.size[0] < SIZE:
        img = img.resize((SIZE, SIZE), Image.NEAREST)
    elif img.size[0] > SIZE:
        img = img.resize((SIZE, SIZE), Image.BILINEAR)
    img.save(IMAGES / "dsa" / name, optimize=True)


def fidelity(seeds: tuple[int, ...] = (0, 1, 2)) -> None:
    """v0 (top) and v1 (bottom) at the same resets: the camera, then DSA channels 0, 1, 2."""
    import gymnasium as gym

    import needlebench  # noqa: F401  (registers the tasks)

    rows = []
    for version in (0, 1):
        env = gym.make(f"NeedlePick-Standard-v{version}", obs_mode="dsa",
                       render_mode="rgb_array")
        for seed in seeds:
            obs, _ = env.reset(seed=seed)
            panels = [np.asarray(Image.fromarray(env.render()).resize((SIZE, SIZE),
                                                                      Image.BILINEAR))]
            panels += [np.repeat(np.asarray(Image.fromarray(obs[..., c]).resize(
                (SIZE, SIZE), Image.NEAREST))[..., None], 3, axis=-1) for c in range(3)]
            rows.append(np.concatenate(panels, axis=1))
        env.close()
    Image.fromarray(np.concatenate(rows, axis=0)).save(IMAGES / "fidelity.png", optimize=True)
    print(f"v0 and v1 at seeds {seeds} -> {IMAGES / 'fidelity.png'}")


def pipeline(task: str = "NeedlePick-Standard-v1", seed: int = 0, steps: int = 8) -> None:
    """One frame, picture by picture through DSA (``dsa.dsa_exact``'s steps) and the mixed
    image; the scripted demonstrator first moves ``steps`` steps so the gripper is near."""
    import gymnasium as gym

    import needlebench  # noqa: F401  (registers the tasks)
    from needlebench.agents.scripted import ScriptedAgent
    from needlebench.tasks import dsa

    (IMAGES / "dsa").mkdir(parents=True, exist_ok=True)
    env = gym.make(task, obs_mode="rgbd")
    agent = ScriptedAgent(env)
    obs, _ = env.reset(seed=seed)
    for _ in range(steps):
        obs, *_ = env.step(agent.act())
    env.close()
    rgb, depth = obs["rgb"], obs["depth"][..., 0]
    needle, gripper = dsa.color_masks(rgb)
    box = dsa.zoom_box(needle)
    with_box = Image.fromarray(rgb)
    if box is not None:
        h, w = needle.shape
        ImageDraw.Draw(with_box).rectangle(
            [box[0] * w, box[1] * h, box[2] * w, box[3] * h], outline=(255, 255, 0), width=12)
    image = dsa.dsa_exact(rgb, depth, obs["segmentation"], bool(obs["gripper_state"]),
                          int(obs["fsm_state"]))
    _save(rgb, "1-rgb.png")
    _save(depth, "2-depth.png")
    _save((needle * 255).astype(np.uint8), "3-needle-mask.png")
    _save((gripper * 255).astype(np.uint8), "4-gripper-mask.png")
    _save(np.asarray(with_box), "5-zoom-box.png")
    for c in range(3):
        _save(image[..., c], f"{6 + c}-channel-{c}.png")
    _save(image, "9-dsa-rgb.png")
    _save(dsa.mixed_image(rgb, obs["depth"]), "10-mixed.png")
    print(f"DSA pipeline of {task} seed {seed} after {steps} steps -> {IMAGES / 'dsa'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=["tasks", "gifs", "dsa", "fidelity"], default=None)
    args = parser.parse_args()
    if args.only in (None, "fidelity"):
        fidelity()
    if args.only in (None, "dsa"):
        pipeline()
    if args.only in (None, "tasks"):
        tasks()
    if args.only in (None, "gifs"):
        gifs()


if __name__ == "__main__":
    main()
