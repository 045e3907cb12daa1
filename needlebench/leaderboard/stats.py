"""Leaderboard statistics (numpy/scipy only), following rliable (Agarwal et al., 2021).

Score matrices are ``(n_runs, n_tasks)``: one row per training seed, one column per task.
Episodes of different seeds are never pooled: a single run gets a Wilson interval over its
own episodes; across seeds, per-run success rates are aggregated (IQM) with a stratified
bootstrap interval.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.stats import trim_mean

Z95 = 1.959964


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """95% Wilson score interval for ``successes`` out of ``n`` Bernoulli trials."""
    if n <= 0 or not 0 <= successes <= n:
        raise ValueError(f"wilson needs 0 <= successes <= n and n > 0, got {successes}/{n}")
    p, z2 = successes / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, float(centre - half)), min(1.0, float(centre + half))


def _matrix(scores: np.ndarray | list) -> np.ndarray:
    scores = np.asarray(scores, dtype=float)
    return scores[:, None] if scores.ndim == 1 else scores


def iqm(scores: np.ndarray | list) -> float:
    """Interquartile mean over all runs and tasks (rliable's ``metrics.aggregate_iqm``)."""
    return float(trim_mean(np.asarray(scores, dtype=float), proportiontocut=0.25, axis=None))


def bootstrap_ci(score_matrix: np.ndarray | list, statistic: Callable[[np.ndarray], float] = iqm,
                 reps: int = 2000, seed: int = 0, size: float = 0.95) -> tuple[float, float]:
    """Percentile interval of ``statistic`` under the stratified bootstrap over runs.

    Each replicate resamples runs with replacement independently within every task column
    (rliable's ``StratifiedBootstrap`` without task bootstrap).
    """
    scores = _matrix(score_matrix)
    n_runs, n_tasks = scores.shape
    rows = np.random.default_rng(seed).integers(0, n_runs, size=(reps, n_runs, n_tasks))
    samples = scores[rows, np.arange(n_tasks)]
    if statistic is iqm:  # the same numbers, all replicates at once
        values = trim_mean(samples.reshape(reps, -1), proportiontocut=0.25, axis=1)
    else:
        values = np.array([statistic(s) for s in samples])
    alpha = 100 * (1 - size) / 2
    low, high = np.percentile(values, [alpha, 100 - alpha])
    return float(low), float(high)


def probability_of_improvement(x: np.ndarray | list, y: np.ndarray | list) -> float:
    """P(X > Y) + 0.5 P(X = Y) per task, averaged over tasks (rliable's definition).

    ``x`` is ``(n_runs_x, n_tasks)``, ``y`` is ``(n_runs_y, n_tasks)``; 1-D means one task.
    """
    x, y = _matrix(x), _matrix(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x has {x.shape[1]} tasks, y has {y.shape[1]}")
    a, b = x[:, None, :], y[None, :, :]
    per_task = ((a > b) + 0.5 * (a == b)).mean(axis=(0, 1))
    return float(per_task.mean())
