"""The DreamerV2 family's declarations: DreamerfD and its variants, each an overlay on every
preset of :mod:`.config` (torch is imported when one is built, not here)."""

from __future__ import annotations

from functools import partial

from ..base import Agent
from ..run_config import RunConfig
from ..spec import register_agent
from .config import PRESETS, supervision


def default_preset() -> str:
    """`paper` with CUDA, `cpu` without"""
    import torch

    return "paper" if torch.cuda.is_available() else "cpu"


def build(run: RunConfig) -> Agent:
    from .agent import Dreamer

    return Dreamer(run.config, name=run.agent, seed=run.seed, device=run.device)


_dreamer = partial(register_agent, build=build, entry="needlebench.agents.dreamer.agent:Dreamer",
                   presets=PRESETS, default_preset=default_preset, supervision=supervision,
                   family="DreamerV2 family")

_dreamer(name="dreamerfd",
         description="DreamerfD, the paper's method: a DreamerV2 world model trained from the "
                     "reward and the protocol's demonstrations, with a behaviour-cloning loss, "
                     "DSA images and the Virtual Clutch.")
# The authors' DreamerV2 baseline (their Dreamer.yaml): BC weight 0 and the scalar inputs; their
# demonstrations stay in the replay, with their batch's updates, and the clutch.
_dreamer(name="dreamerv2", variant={"bc": 0.0, "obs": "mixed"},
         description="The authors' DreamerV2 baseline: DreamerfD without the behaviour-cloning "
                     "loss, on the mixed image and scalars; their demonstrations stay in the "
                     "replay, with their batch's updates, and the clutch.")
_dreamer(name="dreamerv2-no-demos",
         variant={"demos": False, "bc": 0.0, "obs": "mixed", "h_clutch": 0},
         description="DreamerV2 from the reward alone: no demonstrations, mixed image.")
_dreamer(name="dreamerfd-no-bc", variant={"bc": 0.0},
         description="The paper's ablation: DreamerfD without the behaviour-cloning loss.")
_dreamer(name="dreamerfd-no-actor-grad", variant={"reinforce": 0.0},
         description="The paper's ablation: DreamerfD without the actor's REINFORCE gradient.")
_dreamer(name="dreamerfd-no-dsa", variant={"obs": "mixed"},
         description="The paper's ablation: DreamerfD on the mixed image instead of DSA.")
_dreamer(name="dreamerfd-no-clutch", variant={"h_clutch": 0},
         description="The paper's ablation: DreamerfD without the Virtual Clutch.")
