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
    "dreamerv2": {"demos": False, "bc": 0.0, "obs": "mixed", "h_clutch": 0},
    "dreamerfd-no-bc": {"bc": 0.0},
    "dreamerfd-no-actor-grad": {"reinforce": 0.0},
    "dreamerfd-no-dsa": {"obs": "mixed"},
    "dreamerfd-no-clutch": {"h_clutch": 0},
}


def default_preset() -> str:
    import torch

    return "paper" if torch.cuda.is_available() else "cpu"


def _dreamer_fields(preset: str, name: str = "dreamerfd") -> dict[str, Any]:
    """The settable fields of variant ``name`` with ``preset``: overrides are typed, and
    compared, against the variant's own values."""
    from .dreamer.config import preset as get_preset

    fields = get_preset(preset).replace(**DREAMER_VARIANTS[name]).to_dict()
    fields.pop("preset")
    return fields


def _dreamer(name: str):
    def build(seed: int = 0, preset: str | None = None, device: str | None = None,
              overrides: dict[str, Any] | None = None):
        from .dreamer.agent import Dreamer
        from .dreamer.config import preset as get_preset

        cfg = get_preset(preset or default_preset())
        changes = typed_overrides(name, _dreamer_fields(cfg.preset, name), overrides)
        agent = Dreamer(cfg.replace(**{**DREAMER_VARIANTS[name], **changes}), name=name,
                        seed=seed, device=device)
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

    fields = PRESETS[preset].replace(**VARIANTS[name]).to_dict()
    fields.pop("preset")
    return fields


def _cloner(name: str):
    def build(seed: int = 0, preset: str | None = None, device: str | None = None,
              overrides: dict[str, Any] | None = None):
        from .cloning.agent import Cloner
        from .cloning.config import PRESETS, VARIANTS

        preset = preset or "cpu"
        changes = typed_overrides(name, _cloning_fields(preset, name), overrides)
        agent = Cloner(PRESETS[preset].replace(**{**VARIANTS[name], **changes}), name=name,
                       seed=seed, device=device)
        agent.overrides = changes
        return agent
    return build


for _name in ("bc", "dagger"):
    register(_name, AgentSpec(_cloner(_name), ("cpu", "smoke", "tiny"),
                              lambda preset, _n=_name: _cloning_fields(preset, _n),
                              family="cloning"))
