"""The cloners' policy network and random-shift augmentation."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ...tasks.actions import N_ACTIONS, STATE_FIELDS
from .config import CloningConfig
from .data import N_AUX

IMAGE_SHAPE = (64, 64, 3)
N_SCALARS = 5  # jaw closed, one-hot FSM state (read from the DSA image's scalar rows)
N_PREV = N_ACTIONS + 1  # the previous executed action, idle included
STATE_DIM = len(STATE_FIELDS)
_LOW, _HIGH = torch.tensor(list(STATE_FIELDS.values()), dtype=torch.float32).T


class SpatialSoftmax(nn.Module):
    """Feature maps (B, K, H, W) to the K expected image positions (B, 2K) in [-1, 1], with a
    learned temperature (Levine et al. 2016)."""

    def __init__(self) -> None:
        super().__init__()
        self.log_temperature = nn.Parameter(torch.zeros(()))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, k, h, w = x.shape
        p = (x.flatten(2) / self.log_temperature.exp()).softmax(-1).view(b, k, h, w)
        ys, xs = (torch.linspace(-1, 1, n, device=x.device) for n in (h, w))
        return torch.cat([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], -1)


class Coordinates(nn.Module):
    """(B, C, H, W) to (B, C + 2, H, W): the column and row positions in [-1, 1] appended
    (CoordConv, Liu et al. 2018)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, _, h, w = x.shape
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h, device=x.device),
                                torch.linspace(-1, 1, w, device=x.device), indexing="ij")
        return torch.cat([x, xs.expand(b, 1, h, w), ys.expand(b, 1, h, w)], 1)


def _norm(c: int) -> nn.GroupNorm:
    return nn.GroupNorm(8 if c % 8 == 0 else 1, c)


def keypoint_encoder(channels: int, depth: int, keypoints: int) -> nn.Module:
    """Coordinates in; two 3 × 3 convolutions with group norm, the first of stride 2 (64 →
    32); a 1 × 1 convolution to ``keypoints`` maps; their spatial softmax."""
    d = 2 * depth

    def block(c_in: int, stride: int) -> list[nn.Module]:
        return [nn.Conv2d(c_in, d, 3, stride, 1), _norm(d), nn.ReLU()]

    return nn.Sequential(Coordinates(), *block(channels + 2, 2), *block(d, 1),
                         nn.Conv2d(d, keypoints, 1), SpatialSoftmax())


class BasicBlock(nn.Module):
    """ResNet's basic block with group norm in place of batch norm (Diffusion Policy)."""

    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), _norm(c_out),
                                  nn.ReLU(), nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False),
                                  _norm(c_out))
        self.skip = (nn.Identity() if stride == 1 and c_in == c_out else
                     nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), _norm(c_out)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.body(x) + self.skip(x))


def resnet_encoder(channels: int, depth: int) -> nn.Module:
    """ResNet-18's layout for 64 × 64 images, group-normed (robomimic's and Diffusion Policy's
    encoder, ``depth`` wide where theirs is 64): a 3 × 3 stem of stride 2 (no max-pool), four
    stages of two basic blocks (depth, 2·depth, 4·depth, 8·depth; strides 1, 2, 2, 2) to a
    4 × 4 map, flattened as the CNN's is."""
    widths, layers, c = (depth, 2 * depth, 4 * depth, 8 * depth), [], depth
    for i, w in enumerate(widths):
        layers += [BasicBlock(c, w, 1 if i == 0 else 2), BasicBlock(w, w, 1)]
        c = w
    return nn.Sequential(nn.Conv2d(channels, depth, 3, 2, 1, bias=False), _norm(depth),
                         nn.ReLU(), *layers, nn.Flatten())


class PolicyNet(nn.Module):
    """Logits over the 9 actions from ``frames`` observations (newest first) and the extras
    (the DSA image's scalars, the previous action)."""

    def __init__(self, cfg: CloningConfig) -> None:
        super().__init__()
        self.cfg = cfg
        extra = (N_PREV if cfg.prev_action else 0)
        if cfg.obs == "dsa" and cfg.encoder == "keypoints":
            self.encoder = keypoint_encoder(3 * cfg.frames, cfg.depth, cfg.keypoints)
            features, extra = 2 * cfg.keypoints, extra + N_SCALARS
        elif cfg.obs == "dsa" and cfg.encoder == "resnet":
            self.encoder = resnet_encoder(3 * cfg.frames, cfg.depth)
            features, extra = 8 * cfg.depth * 4 * 4, extra + N_SCALARS
        elif cfg.obs == "dsa":
            d, c = cfg.depth, 3 * cfg.frames
            self.encoder = nn.Sequential(
                nn.Conv2d(c, d, 4, 2), nn.ReLU(), nn.Conv2d(d, 2 * d, 4, 2), nn.ReLU(),
                nn.Conv2d(2 * d, 4 * d, 4, 2), nn.ReLU(), nn.Conv2d(4 * d, 8 * d, 4, 2), nn.ReLU(),
                nn.Flatten())
            features, extra = 8 * d * 2 * 2, extra + N_SCALARS
        else:
            self.encoder = nn.Flatten()
            features = STATE_DIM * cfg.frames
        self.head = mlp(features + extra, cfg.hidden, N_ACTIONS)
        # The offset head (``cfg.aux``) reads the image features alone: what it needs must be
        # in them.
        self.aux_head = mlp(features, cfg.hidden, N_AUX) if cfg.aux > 0 else None

    def forward(self, obs: torch.Tensor, extra: torch.Tensor, with_aux: bool = False):
        """``obs``: uint8 images (B, frames, 64, 64, 3) or states (B, frames, 17). The logits;
        with ``with_aux``, (logits, predicted offsets)."""
        if self.cfg.obs == "dsa":
            x = obs.permute(0, 1, 4, 2, 3).flatten(1, 2).float() / 255.0 - 0.5
        else:
            x = 2 * (obs.float() - _LOW.to(obs.device)) / (_HIGH - _LOW).to(obs.device) - 1
        features = self.encoder(x)
        logits = self.head(torch.cat([features, extra], dim=-1))
        return (logits, self.aux_head(features)) if with_aux else logits


def mlp(n_in: int, hidden: int, n_out: int) -> nn.Module:
    """Two hidden ReLU layers."""
    return nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, n_out))


def random_shift(images: np.ndarray, pad: int, rng: np.random.Generator) -> np.ndarray:
    """DrQ's augmentation: pad by replicating edges, crop back at a random offset per sample
    (the same for all of a sample's frames). ``images``: (B, frames, H, W, C) uint8."""
    if pad == 0:
        return images
    b, _, h, w, _ = images.shape
    padded = np.pad(images, ((0, 0), (0, 0), (pad, pad), (pad, pad), (0, 0)), mode="edge")
    dx, dy = rng.integers(0, 2 * pad + 1, size=(2, b))
    return np.stack([padded[i, :, dy[i]:dy[i] + h, dx[i]:dx[i] + w] for i in range(b)])
