"""The uniformly random agent (a floor for every table)."""

from __future__ import annotations

import numpy as np

from ..seeds import acting_stream, episode_key
from ..tasks.actions import N_ACTIONS
from .base import Agent
from .spec import register_agent


class RandomAgent(Agent):
    """Uniform actions from :func:`~needlebench.seeds.acting_stream`: an episode is a pure
    function of the agent's seed and the episode's first observation, so it replays alone."""

    name = "random"
    obs_mode = "state"
    supervision = "none"

    def __init__(self, seed: int = 0) -> None:
        super().__init__(seed)
        self.reset()

    def reset(self) -> None:
        self.key, self.t = None, 0

    def act(self, obs) -> int:
        if self.key is None:
            self.key = episode_key(obs)
        self.t += 1
        stream = acting_stream(self.seed, self.key, self.t)
        return int(np.random.default_rng(stream).integers(N_ACTIONS))


register_agent(name="random", build=lambda run: RandomAgent(seed=run.seed),
               entry=f"{__name__}:RandomAgent", supervision=RandomAgent.supervision,
               description="Uniform random actions: the floor of every table.")
