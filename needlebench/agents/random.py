"""The uniformly random agent (a floor for every table)."""

from __future__ import annotations

import numpy as np

from ..tasks.needle_pick import N_ACTIONS
from .base import Agent


class RandomAgent(Agent):
    name = "random"
    obs_mode = "state"

    def __init__(self, seed: int = 0) -> None:
        super().__init__(seed)
        self.rng = np.random.default_rng(seed)

    def act(self, obs) -> int:
        return int(self.rng.integers(N_ACTIONS))
