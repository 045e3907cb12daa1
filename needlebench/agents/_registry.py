"""Every agent name and how to build it (imported lazily by :func:`make_agent`)."""

from __future__ import annotations

from .base import register
from .random import RandomAgent
from .scripted import ScriptedAgent

register("random")(lambda seed=0, **_: RandomAgent(seed))
register("scripted")(lambda seed=0, **_: ScriptedAgent(seed=seed))

# DreamerfD and its variants: (overrides of the preset) per name.
DREAMER_VARIANTS = {
    "dreamerfd": {},
    "dreamerv2": {"demos": False, "bc": 0.0, "obs": "mixed", "h_clutch": 0},
    "dreamerfd-no-bc": {"bc": 0.0},
    "dreamerfd-no-actor-grad": {"reinforce": 0.0},
    "dreamerfd-no-dsa": {"obs": "mixed"},
    "dreamerfd-no-clutch": {"h_clutch": 0},
}


def default_preset() -> str:
    import torch

    return "paper" if torch.cuda.is_available() else "small"


def _dreamer(name: str):
    def build(seed: int = 0, preset: str | None = None, device: str | None = None, **_):
        from .dreamer.agent import Dreamer
        from .dreamer.config import preset as get_preset

        cfg = get_preset(preset or default_preset()).replace(**DREAMER_VARIANTS[name])
        return Dreamer(cfg, name=name, seed=seed, device=device)
    return build


for _name in DREAMER_VARIANTS:
    register(_name)(_dreamer(_name))


def _ppo(name: str, obs_mode: str):
    def build(seed: int = 0, preset: str | None = None, device: str | None = None, **_):
        from .ppo import PPOAgent

        return PPOAgent(name, obs_mode, seed=seed, preset=preset or "default", device=device)
    return build


register("ppo")(_ppo("ppo", "dsa"))
register("ppo-state")(_ppo("ppo-state", "state"))
