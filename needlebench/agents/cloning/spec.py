"""The cloners' declarations: ``bc`` and ``dagger``, overlays on the presets of :mod:`.config`
(torch is imported when one is built, not here)."""

from __future__ import annotations

from ..base import Agent
from ..run_config import RunConfig
from ..spec import register_agent
from .config import PRESETS, supervision


def build(run: RunConfig) -> Agent:
    from .agent import Cloner

    return Cloner(run.config, name=run.agent, seed=run.seed, device=run.device)


register_agent(name="bc", build=build, entry="needlebench.agents.cloning.agent:Cloner",
               presets=PRESETS, default_preset="cpu", supervision=supervision, family="cloning",
               description="Behaviour cloning: a CNN on the DSA image cloned from the protocol's "
                           "demonstrations (cross-entropy on the demonstrator's action, random "
                           "shifts), sampling at a temperature. `--set obs=state` clones on the "
                           "state instead (privileged: perfect perception).")
register_agent(name="dagger", build=build, entry="needlebench.agents.cloning.agent:Cloner",
               presets=PRESETS, variant={"dagger": True}, default_preset="cpu",
               supervision=supervision, family="cloning",
               description="`bc`, then DAgger: the training steps go to rounds of its own "
                           "β-mixed rollouts, every visited state labelled by the demonstrator "
                           "(the online expert).")
