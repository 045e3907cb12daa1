"""What a DreamerfD checkpoint's world model sees: DSA inputs beside their reconstructions.

    python benchmarks/reconstruction.py RUN_DIR/checkpoint --out recon.png [--episodes 3]

Takes demonstration episodes from the run's own ``demos/`` (fresh ones from probe seeds when
the run has none), filters each through the world model (posterior states, actions as
executed) and decodes them. The PNG has three rows per episode: the input, the
reconstruction, and |error| x4, every ``--every``-th step. Prints the mean squared error per
pixel (in [0, 1] units) over all steps, over the needle's pixels (channel 1, the needle depth
inside the zoom box, non-zero), where a policy must see the needle to act, and over the
gripper's pixels in the full view outside the box (channel 0 between 0 and the box's 255,
below the scalar rows), which tell where the gripper is before it enters the box; with the
share of those the reconstruction draws at least half as bright ("drawn").
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image

import needlebench  # noqa: F401
from needlebench.agents.demos import collect_demos
from needlebench.agents.dreamer.agent import WM_ACTIONS
from needlebench.agents.dreamer.nets import scale_image
from needlebench.agents.registry import from_checkpoint
from needlebench.agents.replay import Replay
from needlebench.agents.run_config import read_run_record
from needlebench.protocols.runner import env_factory
from needlebench.seeds import PROBE_SEED


@torch.no_grad()
def reconstruct(agent, episode: dict) -> tuple[np.ndarray, np.ndarray]:
    """(inputs, reconstructions) of one episode, uint8 (T, 64, 64, 3)."""
    image = torch.as_tensor(episode["image"])[None]
    action = F.one_hot(torch.as_tensor(episode["action"]).long(), WM_ACTIONS).float()[None]
    first = torch.as_tensor(episode["is_first"]).float()[None]
    action = action * (1 - first).unsqueeze(-1)
    embed = agent.wm.embed(scale_image(image), torch.as_tensor(episode["scalars"])[None].float())
    post, _ = agent.wm.rssm.observe(embed, action, first)
    recon = agent.wm.decoder(agent.wm.rssm.feat(post)).float()[0]
    recon = ((recon + 0.5).clamp(0, 1) * 255).round().byte().numpy()
    return episode["image"], recon


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--out", default="recon.png")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--every", type=int, default=3)
    args = parser.parse_args()
    agent = from_checkpoint(args.checkpoint, device="cpu")
    demos = Path(args.checkpoint).parent / "demos"
    with tempfile.TemporaryDirectory() as tmp:
        if not any(demos.glob("ep-*.npz")):
            record = read_run_record(args.checkpoint)
            demos = Path(tmp)
            collect_demos(env_factory(record["task"], agent), 40 * args.episodes, demos,
                          agent.obs_mode, PROBE_SEED)
        episodes = Replay(demos).episodes[:args.episodes]
    rows, err_all, err_needle, err_gripper, drawn = [], [], [], [], []
    for ep in episodes:
        x, y = reconstruct(agent, ep)
        diff = np.abs(x.astype(np.int16) - y.astype(np.int16))
        err_all.append(((diff / 255.0) ** 2).mean())
        mask = x[..., 1] > 0
        if mask.any():
            err_needle.append(((diff[mask] / 255.0) ** 2).mean())
        gripper = (x[..., 0] > 0) & (x[..., 0] < 255)
        gripper[:, :2] = False  # the scalar rows
        if gripper.any():
            err_gripper.append(((diff[..., 0][gripper] / 255.0) ** 2).mean())
            drawn.append((2 * y[..., 0][gripper].astype(np.int16)
                          >= x[..., 0][gripper]).mean())
        keep = slice(0, len(x), args.every)
        rows += [np.concatenate(list(a[keep]), axis=1)
                 for a in (x, y, np.clip(diff * 4, 0, 255).astype(np.uint8))]
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 2), (0, width - r.shape[1]), (0, 0))) for r in rows]
    Image.fromarray(np.concatenate(rows)).resize((width * 2, sum(r.shape[0] for r in rows) * 2),
                                                 Image.NEAREST).save(args.out)
    step = read_run_record(args.checkpoint)["step"]
    print(f"{args.checkpoint} (step {step}): {len(episodes)} episodes, per-pixel MSE "
          f"{np.mean(err_all):.4f} over all pixels, {np.mean(err_needle):.4f} on the needle's, "
          f"{np.mean(err_gripper):.4f} on the gripper's outside the box "
          f"({np.mean(drawn):.2f} drawn) -> {args.out}")


if __name__ == "__main__":
    main()
