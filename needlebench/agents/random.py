"""The uniformly random agent (a floor for every table)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..tasks.needle_pick import N_ACTIONS
from .base import Agent


class RandomAgent(Agent):
    name = "random"
    obs_mode = "state"
    supervision = "none"

    def __init__(self, seed: int = 0) -> None:
        super().__init__(seed)
        self.rng = np.random.default_rng(seed)

    def act(self, obs) -> int:
        return int(self.rng.integers(N_ACTIONS))

    def save(self, directory: str | os.PathLike) -> None:
        """The random state goes with the checkpoint, so a resumed run acts as one that ran on."""
        from ..atomic import write_atomic

        super().save(directory)
        write_atomic(Path(directory) / "rng.json", json.dumps(self.rng.bit_generator.state))

    def load(self, directory: str | os.PathLike) -> None:
        super().load(directory)
        self.rng.bit_generator.state = json.loads((Path(directory) / "rng.json").read_text())
