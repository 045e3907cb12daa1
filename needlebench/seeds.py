"""Every seed stream of needlebench, in one place.

=====================  =================================================  ==================
stream                 seeds                                              used by
=====================  =================================================  ==================
evaluation episodes    ``EVAL_SEED_BASE + 10_000 * train_seed + k``       protocols (runner)
training episodes      :func:`training_seed`: in [2**32, 2**33)           learning agents
demonstrations         :func:`demo_seed` ``+ k``: from 2**33, 10**6 apart  DreamerfD, cloners
diagnostics            ``PROBE_SEED + k``: from 3 * 10**12                 ``benchmarks/``
acting samples         :func:`acting_stream` (agent seed, episode key,    every agent that
                       step)                                              samples when it acts
=====================  =================================================  ==================

Reset seeds of the four episode streams never meet. An agent that samples while it acts
draws from :func:`acting_stream`, keyed by the episode's first observation
(:func:`episode_key`): an evaluation episode is then a pure function of the checkpoint and
its reset seed, so any one of them can be replayed alone (``needlebench leaderboard verify``).
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np

EVAL_SEED_BASE = 1_000_000
PROBE_SEED = 3 * 10**12


def eval_seeds(train_seed: int, episodes: int) -> list[int]:
    """The evaluation episodes of training seed ``train_seed``: the same at every mark."""
    base = EVAL_SEED_BASE + 10_000 * train_seed
    return [base + k for k in range(episodes)]


def training_seed(seed: int, episode: int) -> int:
    """The reset seed of training episode ``episode`` of agent seed ``seed``.

    A pure function of both, so a resumed run starts its next episode from a seed of its own
    run; in [2**32, 2**33), so never an evaluation or demonstration seed.
    """
    return 2**32 + int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


def demo_seed(seed: int) -> int:
    """The reset seed of the first demonstration episode of agent seed ``seed`` (episode k uses
    ``demo_seed(seed) + k``): at least 2**33, a million apart per seed, so no two training seeds
    share demonstrations and none is an evaluation or training seed."""
    return 2**33 + 1_000_000 * seed


def episode_key(obs: Any) -> int:
    """A 32-bit key of an episode's first observation (an array, or a dict of arrays)."""
    parts = [obs[k] for k in sorted(obs)] if isinstance(obs, dict) else [obs]
    key = 0
    for part in parts:
        key = zlib.crc32(np.ascontiguousarray(part).tobytes(), key)
    return key


def acting_stream(seed: int, key: int, step: int) -> np.random.SeedSequence:
    """The samples of step ``step`` of the episode keyed ``key``, for agent seed ``seed``."""
    return np.random.SeedSequence([seed, key, step])
