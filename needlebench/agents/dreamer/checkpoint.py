"""A Dreamer checkpoint's ``model.pt``: the training state, or the acting weights only.

The training state (``save``) is everything a resumed run needs: every network, optimiser,
the update count, the replay's size and both random states. The acting weights
(``save_acting``, for checkpoints shipped with the leaderboard) are the encoder, RSSM and
actor, about a fifth of the weights: the world model's image, reward and discount heads, the
critics and the optimisers are left out, since acting never reads them. Both are tensors and
plain data, loaded with ``weights_only`` (:func:`~needlebench.untrusted.load_torch`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from ...atomic import atomic_path
from ...untrusted import load_torch

Dreamer = Any  # .agent.Dreamer (not imported: it imports this module)
MODEL = "model.pt"
#: World-model modules acting never reads.
HEADS = ("decoder.", "reward.", "discount.")


def training_state(agent: Dreamer) -> dict:
    ac = agent.ac
    return {
        "wm": agent.wm.state_dict(), "actor": ac.actor.state_dict(),
        "critic": ac.critic.state_dict(), "slow_critic": ac.slow_critic.state_dict(),
        "opt_model": agent.wm.opt.state_dict(), "opt_actor": ac.opt_actor.state_dict(),
        "opt_critic": ac.opt_critic.state_dict(), "updates": ac.updates, "seed": agent.seed,
        "replay_episodes": agent._replay.n_episodes if agent._replay is not None else 0,
        "rng": agent.rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
    }


def acting_state(agent: Dreamer) -> dict:
    wm = {k: v for k, v in agent.wm.state_dict().items() if not k.startswith(HEADS)}
    return {"acting": True, "wm": wm, "actor": agent.ac.actor.state_dict(), "seed": agent.seed}


def write(directory: Path, state: dict) -> None:
    with atomic_path(directory / MODEL) as tmp:
        torch.save(state, tmp)


def restore(agent: Dreamer, directory: Path) -> bool:
    """Load ``directory``'s ``model.pt`` into ``agent``; whether it held acting weights only.
    A file of other shapes or keys is one clear line."""
    path = directory / MODEL
    state = load_torch(path, agent.device)  # tensors and plain data only
    acting = isinstance(state, dict) and state.get("acting") is True
    ac = agent.ac
    try:
        if acting:
            missing, unexpected = agent.wm.load_state_dict(state["wm"], strict=False)
            if unexpected or not all(k.startswith(HEADS) for k in missing):
                raise KeyError(f"{sorted(unexpected) or sorted(missing)} are not the acting "
                               "modules' weights")
            ac.actor.load_state_dict(state["actor"])
            agent.seed = int(state["seed"])
            return True
        modules = {"wm": agent.wm, "actor": ac.actor, "critic": ac.critic,
                   "slow_critic": ac.slow_critic, "opt_model": agent.wm.opt,
                   "opt_actor": ac.opt_actor, "opt_critic": ac.opt_critic}
        for key, module in modules.items():
            module.load_state_dict(state[key])
        ac.updates, agent.seed = int(state["updates"]), int(state["seed"])
        agent._resume_episodes = state.get("replay_episodes")
        agent.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
    except Exception as exc:
        raise ValueError(f"cannot load {str(path)!r}: {type(exc).__name__}: {exc}") from None
    return False
