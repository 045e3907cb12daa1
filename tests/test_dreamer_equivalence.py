"""The fused update computes what the reference does: one world-model pass over both batches
against one pass per batch, with the latent samples fixed by noise."""

import sys
from pathlib import Path

import numpy as np
import torch

from needlebench.agents.dreamer.agent import Dreamer
from needlebench.agents.dreamer.config import PRESETS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from dreamer_speed import synthetic_replay  # noqa: E402


def per_batch_losses(wm, batches, noise):
    """The reference: :meth:`WorldModel.losses` one source at a time."""
    out, posts = {}, {}
    for name in batches:
        terms, post = type(wm).losses(wm, {name: batches[name]}, {name: noise[name]})
        out.update(terms)
        posts.update(post)
    return out, posts


def _pair(seed: int = 3, preset: str = "tiny"):
    cfg = PRESETS[preset].replace(update="fused")
    fast, ref = Dreamer(cfg, seed=seed), Dreamer(cfg, seed=seed)
    ref.wm.losses = lambda batches, noise: per_batch_losses(ref.wm, batches, noise)
    return fast, ref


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


def test_the_rewritten_layers_compute_what_the_plain_ones_do():
    from needlebench.agents.dreamer.nets import ConvDecoder
    from needlebench.agents.dreamer.rssm import RSSM

    torch.manual_seed(0)
    dec = ConvDecoder(48, 4)
    feat = torch.randn(3, 2, 48)
    plain = dec.net(dec.fc(feat).reshape(-1, 32 * 4, 1, 1)).permute(0, 2, 3, 1)
    torch.testing.assert_close(dec(feat), plain.reshape(3, 2, 64, 64, 3))
    rssm = RSSM(embed=20, actions=10, deter=16, stoch=4, classes=5, units=24)
    prev = {k: torch.randn_like(v) for k, v in rssm.initial(6).items()}
    action, embed, first = torch.randn(6, 10), torch.randn(6, 20), torch.zeros(6)
    post, prior = rssm.obs_step(prev, action, embed, first, sample=False)
    deter = rssm.cell(rssm.img_in(torch.cat([prev["stoch"].flatten(-2), action], -1)),
                      prev["deter"])
    torch.testing.assert_close(post["deter"], deter)
    torch.testing.assert_close(post["logits"].flatten(-2),
                               rssm.obs_out(torch.cat([deter, embed], -1)))
    torch.testing.assert_close(prior["logits"].flatten(-2), rssm.img_out(deter))


def test_inverse_cdf_samples_follow_the_probabilities():
    from needlebench.agents.dreamer.rssm import sample_index

    torch.manual_seed(0)
    probs = torch.tensor([0.1, 0.0, 0.6, 0.3]).expand(200_000, 4)
    counts = torch.bincount(sample_index(probs), minlength=4).float() / len(probs)
    assert counts[1] == 0  # a class of probability 0 is never drawn
    torch.testing.assert_close(counts, probs[0], atol=5e-3, rtol=0)
    assert sample_index(probs[:1], torch.tensor([0.0])) == 0
    assert sample_index(probs[:1], torch.tensor([0.999999])) == 3
