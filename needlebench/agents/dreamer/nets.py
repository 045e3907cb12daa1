"""Networks: image encoder/decoder, MLPs, and the optimiser step they share."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def scale_image(image) -> torch.Tensor:
    """uint8 images (array or tensor) as the networks see them: float in [−0.5, 0.5]."""
    return torch.as_tensor(image).float().div(255).sub(0.5)


class ConvEncoder(nn.Module):
    """Four convolutions, kernel 4, stride 2, depths d·(1, 2, 4, 8), ELU: 64×64×3 → vector."""

    def __init__(self, depth: int, channels: int = 3) -> None:
        super().__init__()
        layers, c = [], channels
        for k in (1, 2, 4, 8):
            layers += [nn.Conv2d(c, depth * k, 4, 2), nn.ELU()]
            c = depth * k
        self.net = nn.Sequential(*layers, nn.Flatten())
        self.out_dim = depth * 8 * 2 * 2

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """``image``: (..., 64, 64, 3) in [−0.5, 0.5]."""
        lead = image.shape[:-3]
        x = image.reshape(-1, *image.shape[-3:]).permute(0, 3, 1, 2)
        return self.net(x).reshape(*lead, -1)


class ConvDecoder(nn.Module):
    """Mirror of the encoder: feature → mean of a unit-variance Normal over the image."""

    def __init__(self, feat: int, depth: int, channels: int = 3) -> None:
        super().__init__()
        self.depth = depth
        self.fc = nn.Linear(feat, 32 * depth)
        self.net = nn.Sequential(
            nn.ConvTranspose2d(32 * depth, 4 * depth, 5, 2), nn.ELU(),
            nn.ConvTranspose2d(4 * depth, 2 * depth, 5, 2), nn.ELU(),
            nn.ConvTranspose2d(2 * depth, depth, 6, 2), nn.ELU(),
            nn.ConvTranspose2d(depth, channels, 6, 2),
        )

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        lead = feat.shape[:-1]
        # The first transposed convolution sees a 1 × 1 input: it is a matrix product, and
        # computed as one (the same sums, several times faster than the convolution on a CPU).
        first = self.net[0]
        x = F.linear(self.fc(feat).reshape(-1, 32 * self.depth), first.weight.flatten(1).T)
        x = x.reshape(-1, *first.weight.shape[1:]) + first.bias[:, None, None]
        return self.net[1:](x).permute(0, 2, 3, 1).reshape(*lead, 64, 64, -1)


class MLP(nn.Module):
    """``layers`` × (Linear, LayerNorm, ELU), then a linear output."""

    def __init__(self, inp: int, out: int, units: int, layers: int) -> None:
        super().__init__()
        mods, d = [], inp
        for _ in range(layers):
            mods += [nn.Linear(d, units), nn.LayerNorm(units), nn.ELU()]
            d = units
        mods.append(nn.Linear(d, out))
        self.net = nn.Sequential(*mods)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def autocast(device: torch.device) -> torch.autocast:
    """bfloat16 mixed precision on a GPU; a no-op on the CPU."""
    return torch.autocast("cuda", dtype=torch.bfloat16, enabled=device.type == "cuda")


def optimiser(params, lr: float, cfg) -> torch.optim.Optimizer:
    """AdamW as in DreamerV2 (``cfg.adam_eps``, ``cfg.weight_decay``), multi-tensor."""
    return torch.optim.AdamW(params, lr=lr, eps=cfg.adam_eps, weight_decay=cfg.weight_decay,
                             foreach=True)


def step(opt: torch.optim.Optimizer, loss: torch.Tensor, module: nn.Module, clip: float) -> None:
    """One optimiser step with the gradient norm clipped to ``clip``."""
    opt.zero_grad(set_to_none=True)
    loss.backward()
    nn.utils.clip_grad_norm_(module.parameters(), clip, foreach=True)
    opt.step()
