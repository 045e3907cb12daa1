"""Every agent name, its presets, its settable hyperparameters and how to build it.

Imported lazily by :func:`~needlebench.agents.base.make_agent`; nothing heavy (torch, SB3) is
imported until an agent is built.
"""

from __future__ import annotations

from typing import Any

from .base import AgentSpec, register, typed_overrides
from .random import RandomAgent
from .scripted import ScriptedAgent


def _plain(cls):
    def build(seed: int = 0, preset: str | None = None, device: str | None = None,
              overrides: dict[str, Any] | None = None):
        return cls(seed=seed)
    return build


register("random", AgentSpec(_plain(RandomAgent)))
register("scripted", AgentSpec(_plain(ScriptedAgent)))

# DreamerfD and its variants: (overrides of the preset) per name.
DREAMER_VARIANTS = {
    "dreamerfd": {},
    # The authors' DreamerV2 baseline (their Dreamer.yaml): BC weight 0 and the scalar inputs;
    # their demonstrations stay in the replay, with their batch's updates, and the clutch.
    "dreamerv2": {"bc": 0.0, "obs": "mixed"},
    # DreamerV2 with no demonstrations at all (the reward alone), image and scalars.
    "dreamerv2-no-demos": {"demos": False, "bc": 0.0, "obs": "mixed", "h_clutch": 0},
    "dreamerfd-no-bc": {"bc": 0.0},
    "dreamerfd-no-actor-grad": {"reinforce": 0.0},
    "dreamerfd-no-dsa": {"obs": "mixed"},
    "dreamerfd-no-clutch": {"h_clutch": 0},
}


def default_preset() -> str:
    import torch

    return "paper" if torch.cuda.is_available() else "cpu"


def _fields(cfg) -> dict[str, Any]:
    """A config's settable fields (all but its preset name)."""
    fields = cfg.to_dict()
    fields.pop("preset")
    return fields


def _overlay(name: str, cfg, variant: dict, overrides: dict[str, Any] | None):
    """Variant ``name``'s config: the preset ``cfg`` overlaid by ``variant``, then by
    ``overrides`` typed and compared against the variant's own values; and those changes."""
    cfg = cfg.replace(**variant)
    changes = typed_overrides(name, _fields(cfg), overrides)
    return cfg.replace(**changes), changes


def _dreamer_fields(preset: str, name: str = "dreamerfd") -> dict[str, Any]:
    from .dreamer.config import preset as get_preset

    return _fields(get_preset(preset).replace(**DREAMER_VARIANTS[name]))


def _dreamer(name: str):
    def build(seed: int = 0, preset: str | None = None, device: str | None = None,
              overrides: dict[str, Any] | None = None):
        from .dreamer.agent import Dreamer
        from .dreamer.config import preset as get_preset

        cfg, changes = _overlay(name, get_preset(preset or default_preset()),
                                DREAMER_VARIANTS[name], overrides)
        agent = Dreamer(cfg, name=name, seed=seed, device=device)
        agent.overrides = changes
        return agent
    return build


def _dreamer_presets() -> tuple[str, ...]:
    from .dreamer.config import PRESETS

    return tuple(PRESETS)


for _name in DREAMER_VARIANTS:
    register(_name, AgentSpec(_dreamer(_name), _dreamer_presets(),
                              lambda preset, _n=_name: _dreamer_fields(preset, _n),
                              family="DreamerV2 family"))


def _ppo_fields(preset: str) -> dict[str, Any]:
    from .ppo import PRESETS

    return dict(PRESETS[preset])


def _ppo(name: str, obs_mode: str):
    def build(seed: int = 0, preset: str | None = None, device: str | None = None,
              overrides: dict[str, Any] | None = None):
        from .ppo import PPOAgent

        preset = preset or "default"
        changes = typed_overrides(name, _ppo_fields(preset), overrides)
        agent = PPOAgent(name, obs_mode, seed=seed, preset=preset, device=device,
                         params=changes)
        agent.overrides = changes
        return agent
    return build


def _ppo_presets() -> tuple[str, ...]:
    from .ppo import PRESETS

    return tuple(PRESETS)


register("ppo", AgentSpec(_ppo("ppo", "dsa"), _ppo_presets(), _ppo_fields))
register("ppo-state", AgentSpec(_ppo("ppo-state", "state"), _ppo_presets(), _ppo_fields))


def _cloning_fields(preset: str, name: str = "bc") -> dict[str, Any]:
    from .cloning.config import PRESETS, VARIANTS

    return _fields(PRESETS[preset].replace(**VARIANTS[name]))


def _cloner(name: str):
    def build(seed: int = 0, preset: str | None = None, device: str | None = None,
              overrides: dict[str, Any] | None = None):
        from .cloning.agent import Cloner
        from .cloning.config import PRESETS, VARIANTS

        cfg, changes = _overlay(name, PRESETS[preset or "cpu"], VARIANTS[name], overrides)
        agent = Cloner(cfg, name=name, seed=seed, device=device)
        agent.overrides = changes
        return agent
    return build


for _name in ("bc", "dagger"):
    register(_name, AgentSpec(_cloner(_name), ("cpu", "smoke", "tiny"),
                              lambda preset, _n=_name: _cloning_fields(preset, _n),
                              family="cloning"))
