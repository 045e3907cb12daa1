"""The world model: image encoder, RSSM, image/reward/discount heads, its loss and optimiser.

Loss per sequence step: image NLL (unit-variance Normal), reward MSE, discount Bernoulli on
γ·(1 − terminal), and DreamerV2's balanced KL. DreamerfD trains on a policy batch and a
demonstration batch; each source's loss is its own mean, and the model loss is their sum.
:meth:`WorldModel.train_step` steps on the sources it is given, in one pass over their
concatenated batch: the numbers one pass per source gives, because the latent samples are fixed
by noise drawn per source beforehand (``tests/test_dreamer_equivalence.py``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..replay import N_SCALARS
from .config import DreamerConfig
from .nets import MLP, ConvDecoder, ConvEncoder, autocast, optimiser, step
from .rssm import RSSM, State, kl_balance

Batch = dict[str, torch.Tensor]
TERMS = ("image_nll", "reward_loss", "discount_loss", "kl")


class WorldModel(nn.Module):
    def __init__(self, cfg: DreamerConfig, actions: int) -> None:
        super().__init__()
        self.cfg = cfg
        self.encoder = ConvEncoder(cfg.cnn_depth)
        embed = self.encoder.out_dim
        self.mixed = cfg.obs == "mixed"
        if self.mixed:  # the DreamerV2 baseline: scalars through an MLP encoder
            self.scalar_encoder = MLP(N_SCALARS, cfg.units, cfg.units, 1)
            embed += cfg.units
        self.rssm = RSSM(embed, actions, cfg.deter, cfg.stoch, cfg.classes, cfg.units)
        feat = self.rssm.feat_dim
        self.decoder = ConvDecoder(feat, cfg.cnn_depth)
        self.reward = MLP(feat, 1, cfg.units, cfg.layers)
        self.discount = MLP(feat, 1, cfg.units, cfg.layers)
        self.opt = optimiser(self.parameters(), cfg.lr_model, cfg)

    def embed(self, image: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        e = self.encoder(image)
        if self.mixed:
            e = torch.cat([e, self.scalar_encoder(scalars)], -1)
        return e

    def terms(self, data: Batch, noise: torch.Tensor | None = None
              ) -> tuple[dict[str, torch.Tensor], State]:
        """Each loss term per (batch, time) step, and the posterior states."""
        cfg = self.cfg
        embed = self.embed(data["image"], data["scalars"])
        post, prior = self.rssm.observe(embed, data["action"], data["is_first"], noise=noise)
        feat = self.rssm.feat(post)
        image_nll = 0.5 * (self.decoder(feat).float() - data["image"]).pow(2).sum((-3, -2, -1))
        reward_loss = 0.5 * (self.reward(feat).squeeze(-1).float() - data["reward"]).pow(2)
        cont = cfg.discount * (1.0 - data["is_terminal"])
        disc_loss = F.binary_cross_entropy_with_logits(
            self.discount(feat).squeeze(-1).float(), cont, reduction="none")
        kl = kl_balance(post["logits"].float(), prior["logits"].float(), cfg.kl_balance,
                        cfg.free_nats)
        return dict(zip(TERMS, (image_nll, reward_loss, disc_loss, kl))), post

    def _loss(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        cfg = self.cfg
        return (terms["image_nll"] + cfg.reward_scale * terms["reward_loss"]
                + terms["discount_loss"] + cfg.kl_scale * terms["kl"]).mean()

    def losses(self, batches: dict[str, Batch], noise: dict[str, torch.Tensor]
               ) -> tuple[dict[str, torch.Tensor], dict[str, State]]:
        """Per source: its terms' means and ``loss``; and its posteriors."""
        if len(batches) > 1:
            sizes = [len(b["reward"]) for b in batches.values()]
            data = {k: torch.cat([b[k] for b in batches.values()]) for k in next(
                iter(batches.values()))}
            terms, post = self.terms(data, torch.cat(list(noise.values())))
            split_terms = {k: v.split(sizes) for k, v in terms.items()}
            split_post = {k: v.split(sizes) for k, v in post.items()}
            per_source = {name: ({k: v[i] for k, v in split_terms.items()},
                                 {k: v[i] for k, v in split_post.items()})
                          for i, name in enumerate(batches)}
        else:
            per_source = {name: self.terms(b, noise[name]) for name, b in batches.items()}
        out, posts = {}, {}
        for name, (terms, post) in per_source.items():
            out.update({f"{name}_{k}": v.mean() for k, v in terms.items()})
            out[f"{name}_loss"] = self._loss(terms)
            posts[name] = post
        return out, posts

    def train_step(self, batches: dict[str, Batch]) -> tuple[dict[str, State],
                                                             dict[str, torch.Tensor]]:
        """One optimiser step on the sum of the sources' losses; returns posteriors and
        the loss terms (detached tensors: no synchronisation inside the update)."""
        noise = {name: self.rssm.noise(*b["reward"].shape, b["reward"].device)
                 for name, b in batches.items()}
        with autocast(next(self.parameters()).device):
            metrics, posts = self.losses(batches, noise)
        loss = sum(metrics.pop(f"{name}_loss") for name in batches)
        step(self.opt, loss, self, self.cfg.grad_clip)
        metrics["model_loss"] = loss
        return posts, {k: v.detach() for k, v in metrics.items()}
