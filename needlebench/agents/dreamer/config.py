"""DreamerfD / DreamerV2 hyperparameters: the paper's table and CPU-sized presets."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

UPDATES = ("authors", "fused")


@dataclass(frozen=True)
class DreamerConfig:
    # World model (DreamerV2 defaults; RSSM size from the paper's table).
    deter: int = 512
    stoch: int = 32
    classes: int = 32
    cnn_depth: int = 48
    units: int = 400
    layers: int = 4
    # Losses.
    kl_scale: float = 1.0  # β_kl
    kl_balance: float = 0.8  # weight of the prior term
    free_nats: float = 0.0
    reward_scale: float = 1.0
    discount: float = 0.999  # γ
    lam: float = 0.95  # λ
    # Behaviour.
    horizon: int = 15  # H
    reinforce: float = 1.0  # β_r (β_a in the table)
    entropy: float = 2e-3  # β_e
    bc: float = 1.0  # β_bc
    slow_critic_every: int = 100
    # Optimisation.
    lr_model: float = 2e-4
    lr_critic: float = 4e-5
    lr_actor: float = 2e-5
    adam_eps: float = 1e-5
    weight_decay: float = 1e-6
    grad_clip: float = 100.0
    # Data.
    batch: int = 70  # M
    length: int = 10  # N
    train_every: int = 50  # L_every
    train_updates: int = 100  # K
    pretrain_updates: int = 100  # L_pre
    # DreamerfD switches.
    demos: bool = True
    # The policy batch is sampled from the policy's episodes and the demonstrations together,
    # as the authors' code does (their demonstrations also sit in the training replay).
    demos_in_replay: bool = True
    obs: str = "dsa"  # "dsa" or "mixed" (mixed: image + scalars through an MLP)
    h_clutch: int = 6
    # Evaluation acts greedily, as the authors' (DreamerV2's eval mode): the actor's mode, with
    # latents still sampled unless ``eval_state_mean`` (DreamerV2's default: sampled).
    # ``eval_sample`` samples actions as in training instead.
    eval_sample: bool = False
    eval_state_mean: bool = False
    # Behaviour cloning skips the first ``bc_skip`` posterior states of each chunk, whose
    # posterior has not settled yet (the authors' config skips 2).
    bc_skip: int = 2
    # BC on −log Σ π(a) over the demonstrator's equally good actions (its moves commute, so
    # about 65 % of its decisions have several; `benchmarks/demo_ties.py`) instead of the NLL of
    # the one it took (the paper's). The demonstrations then store those sets.
    bc_set: bool = False
    # One update (`Dreamer.update`). "authors": one train call of the authors' code: a world-
    # model step on the policy batch, a second on the demonstration batch, an actor and critic
    # step imagining from each batch's posteriors, both actor steps with the BC loss (two
    # model, two actor, two critic steps). "fused": one world-model step on both batches in one
    # pass, one actor and critic step imagining from all their posteriors.
    update: str = "authors"
    preset: str = "paper"

    def __post_init__(self) -> None:
        positive = ("deter", "stoch", "classes", "cnn_depth", "units", "layers", "horizon",
                    "slow_critic_every", "batch", "length", "train_every")
        for name in positive:
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)!r}")
        for name in ("train_updates", "pretrain_updates", "h_clutch", "bc_skip"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        for name in ("lr_model", "lr_critic", "lr_actor", "adam_eps"):
            if not 0 < getattr(self, name) < 1:
                raise ValueError(f"{name} must lie in (0, 1), got {getattr(self, name)!r}")
        if not (0 <= self.lam <= 1 and 0 <= self.discount <= 1 and 0 <= self.kl_balance <= 1):
            raise ValueError("lam, discount and kl_balance must lie in [0, 1]")
        for name in ("kl_scale", "free_nats", "reward_scale", "reinforce", "entropy", "bc",
                     "weight_decay", "grad_clip"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
        if self.grad_clip == 0:
            raise ValueError("grad_clip must be positive, got 0")
        if self.obs not in ("dsa", "mixed"):
            raise ValueError(f"obs must be 'dsa' or 'mixed', got {self.obs!r}")
        if self.update not in UPDATES:
            raise ValueError(f"update must be one of {', '.join(UPDATES)}, got {self.update!r}")

    def replace(self, **changes) -> "DreamerConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


#: Fields added or removed since some checkpoints were saved, at the value that behaves as the
#: field's absence: such a checkpoint still loads when the field has that value.
COMPATIBLE_FIELDS = {"bc_set": False, "prefill_random": 0}

# Presets are overlays: each names what it changes from the one above it.
_PAPER = DreamerConfig(pretrain_updates=0)
# The earlier CPU preset (8-deep CNN, batches of 8, actor lr above the critic's): kept as the
# throughput benchmark's configuration (`benchmarks/dreamer_speed.py --compare`) and as
# `smoke`'s networks. Departs from the paper on purpose; `cpu` starves less.
_SMALL = _PAPER.replace(
    deter=128, stoch=16, classes=16, cnn_depth=8, units=128, layers=2, batch=8,
    train_updates=15, pretrain_updates=1500, lr_model=1e-3, lr_critic=3e-4, lr_actor=1e-3,
    update="fused", preset="small")
# The 2-core CPU default for learning runs (quick-train): not starved like `small`, a 16-deep
# CNN, batches of 16 × 10, the actor's learning rate below the critic's as in the paper's table,
# 1,000 demo-only updates then 5 per 50 steps.
_CPU = _SMALL.replace(cnn_depth=16, batch=16, train_updates=5, pretrain_updates=1000,
                      lr_critic=4e-4, lr_actor=2e-4, preset="cpu")

PRESETS: dict[str, DreamerConfig] = {
    # The authors' schedule: 100 train calls every 50 policy steps, none before the first
    # (their `pretrain: 100` is read by no code).
    "paper": _PAPER,
    "small": _SMALL,
    "cpu": _CPU,
    # `cpu`'s networks and batch at the authors' replay ratio: their update, 100 calls every 50
    # policy steps, no pretraining (`benchmarks/dreamer_speed.py` measures its calls/s).
    "cpu-authors": _CPU.replace(train_updates=100, pretrain_updates=0, update="authors",
                                preset="cpu-authors"),
    # `needlebench run --protocol smoke` (the quick start): `small`'s networks, 50 pretraining
    # updates and 10 per 50 steps, so the pipeline runs end to end in a minute.
    "smoke": _SMALL.replace(train_updates=10, pretrain_updates=50, preset="smoke"),
    # Tests: a few milliseconds per update.
    "tiny": _PAPER.replace(
        deter=32, stoch=4, classes=4, cnn_depth=4, units=32, layers=1, batch=4, length=5,
        horizon=3, train_every=10, train_updates=1, pretrain_updates=2, lr_model=1e-3,
        lr_critic=1e-3, lr_actor=1e-3, preset="tiny"),
}


def preset(name: str) -> DreamerConfig:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name]


def supervision(config: Mapping[str, Any]) -> str:
    """What a Dreamer with ``config`` learns from: demonstrations unless it turns them off."""
    return "reward" if config.get("demos", True) is False else "reward+demos"
