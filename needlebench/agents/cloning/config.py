"""BC / DAgger hyperparameters and presets (every field settable with ``--set``)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

from ..scripted import APPROACHES

ENCODERS = ("conv", "keypoints", "resnet")
#: Fields added since checkpoints were saved, at the value that behaves as their absence.
COMPATIBLE_FIELDS = {"encoder": "conv", "keypoints": 32, "ema": 0.0, "aux": 0.0,
                     "approach": "high"}


@dataclass(frozen=True)
class CloningConfig:
    # Observation: the DSA image (DreamerfD's, with its Virtual Clutch) or the privileged state.
    obs: str = "dsa"
    h_clutch: int = 6
    frames: int = 1  # images stacked, newest first (1: the single image, as DreamerfD's input)
    prev_action: bool = False  # the previous executed action (one-hot, idle included) as input
    # Network: ``encoder="conv"``, a 4-layer stride-2 CNN (depth, 2·depth, 4·depth, 8·depth);
    # ``"keypoints"``, coordinate channels in, a 2-layer group-normed CNN (2·depth wide, the
    # first of stride 2) and a spatial softmax to ``keypoints`` expected image positions (Levine et al.
    # 2016, robomimic); ``"resnet"``, ResNet-18's layout with group norm, ``depth`` wide
    # (robomimic, Diffusion Policy); then an MLP.
    encoder: str = "conv"
    depth: int = 16
    keypoints: int = 32
    hidden: int = 256
    # Acting weights: 0 acts with the trained weights; in (0, 1) with their exponential moving
    # average over updates at this decay (the Diffusion Policy / robomimic practice).
    ema: float = 0.0
    # Acting (evaluation and DAgger's roll-outs): actions sampled from softmax(logits / T),
    # from a stream seeded by the agent's seed, the episode's first observation and the step,
    # so an episode replays alike; 0: greedy. Greedy locks the image policy into two-step
    # cycles (x+ / x−, yaw+ / yaw−) where two actions are close (docs/cloning.md).
    temperature: float = 0.5
    # Optimisation: cross-entropy on the demonstrator's own action (``bc_set``: −log Σ π(a)
    # over its equally good actions instead; not the default, see the README).
    lr: float = 1e-3
    weight_decay: float = 1e-5
    batch: int = 64
    shift: int = 4  # random-shift augmentation, ± pixels (DrQ); 0 turns it off
    bc_updates: int = 3000  # updates on the demonstrations before the first step
    bc_set: bool = False
    # Auxiliary target (training only, its own supervision label): a head on the image
    # features predicts the simulator's gripper–needle offset in action steps
    # (:func:`~needlebench.agents.scripted.offset`), its Huber loss weighted by ``aux``; 0: off.
    aux: float = 0.0
    # The demonstrator's approach (:data:`~needlebench.agents.scripted.APPROACHES`): "high"
    # aligns at the start height (the default); "low" descends to its safe height
    # first, so the jaws lie inside the DSA zoom box while it aligns (docs/cloning.md).
    approach: str = "high"
    # DAgger (Ross, Gordon and Bagnell 2011): every ``chunk`` policy steps, label the states
    # visited with the demonstrator's action, aggregate, and make ``round_updates`` updates on
    # the whole aggregate. Round i (from 1) executes the demonstrator's action with probability
    # ``beta · beta_decay ** (i − 1)``, else the policy's own (as it acts in evaluation).
    dagger: bool = False
    chunk: int = 2000
    round_updates: int = 1500
    beta: float = 0.5
    beta_decay: float = 0.5
    preset: str = "cpu"

    def __post_init__(self) -> None:
        if self.obs not in ("dsa", "state"):
            raise ValueError(f"obs must be 'dsa' or 'state', got {self.obs!r}")
        if self.encoder not in ENCODERS:
            raise ValueError(f"encoder must be one of {', '.join(ENCODERS)}, got "
                             f"{self.encoder!r}")
        if self.approach not in APPROACHES:
            raise ValueError(f"approach must be one of {', '.join(APPROACHES)}, got "
                             f"{self.approach!r}")
        if not (math.isfinite(self.aux) and self.aux >= 0):
            raise ValueError(f"aux must be finite and non-negative, got {self.aux!r}")
        if self.aux > 0 and self.obs != "dsa":
            raise ValueError(f"aux={self.aux!r} needs obs='dsa' (the state holds the offset)")
        if not (math.isfinite(self.ema) and 0 <= self.ema < 1):
            raise ValueError(f"ema must lie in [0, 1), got {self.ema!r}")
        for name in ("frames", "depth", "keypoints", "hidden", "batch", "chunk"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)!r}")
        for name in ("h_clutch", "shift", "bc_updates", "round_updates"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        if not (math.isfinite(self.lr) and 0 < self.lr < 1):
            raise ValueError(f"lr must lie in (0, 1), got {self.lr!r}")
        if not (math.isfinite(self.weight_decay) and self.weight_decay >= 0):
            raise ValueError(f"weight_decay must be finite and non-negative, got "
                             f"{self.weight_decay!r}")
        if not (math.isfinite(self.temperature) and self.temperature >= 0):
            raise ValueError(f"temperature must be finite and non-negative, got "
                             f"{self.temperature!r}")
        for name in ("beta", "beta_decay"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must lie in [0, 1], got {getattr(self, name)!r}")

    def replace(self, **changes) -> "CloningConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def beta_at(self, round_: int) -> float:
        """The demonstrator's share of the actions in DAgger round ``round_`` (from 1)."""
        return self.beta * self.beta_decay ** (round_ - 1)


_CPU = CloningConfig()

#: Presets, as overlays on the CPU default.
PRESETS: dict[str, CloningConfig] = {
    # The 2-core CPU default (quick-train).
    "cpu": _CPU,
    # `needlebench run --protocol smoke`: the pipeline end to end in well under a minute.
    "smoke": _CPU.replace(depth=8, hidden=64, bc_updates=100, chunk=100, round_updates=50,
                          preset="smoke"),
    # Tests: milliseconds per update.
    "tiny": _CPU.replace(depth=4, hidden=16, batch=8, bc_updates=4, chunk=20, round_updates=3,
                         preset="tiny"),
}


def supervision(config: Mapping[str, Any]) -> str:
    """What a cloner with ``config`` learns from (files written before the ``dagger`` field
    lack it: their agent's name decides, through its variant's default)."""
    if config.get("obs") == "state":
        return "privileged"
    if config.get("aux", 0) > 0:
        return "state-target"
    return "expert" if config.get("dagger") else "demos"
