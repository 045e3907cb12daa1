"""The fast update computes what the reference does: one world-model pass over both batches
(``fused_update``) against one pass per batch, with the latent samples fixed by noise."""

import sys
from pathlib import Path

import numpy as np
import torch

from needlebench.agents.dreamer.agent import Dreamer
from needlebench.agents.dreamer.config import PRESETS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from dreamer_speed import synthetic_replay  # noqa: E402


def _pair(seed: int = 3, preset: str = "tiny"):
    cfg = PRESETS[preset]
    return (Dreamer(cfg.replace(fused_update=True), seed=seed),
            Dreamer(cfg.replace(fused_update=False), seed=seed))


def test_one_pass_and_two_passes_give_the_same_losses_on_a_fixed_batch():
    fast, ref = _pair(preset="small")
    replay = synthetic_replay(seed=1)
    batches = {"policy": fast._batch(replay), "demo": fast._batch(replay)}
    torch.manual_seed(0)
    noise = {k: fast.wm.rssm.noise(*b["reward"].shape) for k, b in batches.items()}
    a, posts_a = fast.wm.losses(batches, noise)
    b, posts_b = ref.wm.losses(batches, noise)
    assert set(a) == set(b) and len(a) == 10  # 4 terms and the loss, per source
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=1e-5, atol=1e-6, msg=key)
    for name in batches:
        torch.testing.assert_close(posts_a[name]["stoch"], posts_b[name]["stoch"])
    grads = []
    for agent, losses in ((fast, a), (ref, b)):
        agent.wm.zero_grad()
        (losses["policy_loss"] + losses["demo_loss"]).backward()
        grads.append(torch.cat([p.grad.flatten() for p in agent.wm.parameters()
                                if p.grad is not None]))
    torch.testing.assert_close(grads[0], grads[1], rtol=1e-4, atol=1e-6)


def test_a_200_update_training_gives_the_same_loss_curve():
    fast, ref = _pair()
    replay, demos = synthetic_replay(seed=2), synthetic_replay(seed=4)
    curves = []
    for agent in (fast, ref):
        torch.manual_seed(11)
        curves.append([agent.update(replay, demos) for _ in range(200)])
    for key in ("model_loss", "policy_image_nll", "demo_kl", "bc_loss", "actor_loss",
                "critic_loss"):
        x, y = (np.array([m[key] for m in c]) for c in curves)
        np.testing.assert_allclose(x, y, rtol=1e-3, atol=1e-5, err_msg=key)
    assert curves[0][-1]["model_loss"] < curves[0][0]["model_loss"]  # it did learn
