"""Statistics of one table cell: per-seed estimates, curves, improvement over the reference."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .stats import bootstrap_ci, iqm, probability_of_improvement, wilson
from .submissions import Record, RowKey

REFERENCE = "dreamerfd"  # probability of improvement is over this agent
BOOTSTRAP_REPS, BOOTSTRAP_SEED = 2000, 0
Groups = dict[RowKey, list[Record]]  # Record.group -> the runs of that row, by seed
UNVERIFIED = "unverified"  # replay_cell of a row none of whose runs was replayed


@dataclass(frozen=True)
class Cell:
    text: str
    sort: float | None = None


@dataclass(frozen=True)
class Estimate:
    """IQM across seeds with a stratified-bootstrap 95% CI; one seed: its own value, with a
    Wilson interval over its episodes when ``episodes`` = (successes, n) is known."""

    value: float
    seeds: int
    low: float | None = None
    high: float | None = None
    episodes: tuple[int, int] | None = None

    def text(self) -> str:
        if self.seeds > 1:
            return f"{self.value:.2f} [{self.low:.2f}, {self.high:.2f}], {self.seeds} seeds"
        if self.episodes is None:
            return f"{self.value:.2f}, 1 seed"
        s, n = self.episodes
        return f"{self.value:.2f} ({s}/{n} ep., Wilson [{self.low:.2f}, {self.high:.2f}]), 1 seed"

    def cell(self) -> Cell:
        return Cell(self.text(), self.value)


def estimate(matrix: np.ndarray, episodes: tuple[int, int] | None = None) -> Estimate:
    """Aggregate a (seeds x tasks) matrix of per-run success rates."""
    if len(matrix) > 1:
        low, high = bootstrap_ci(matrix, iqm, BOOTSTRAP_REPS, BOOTSTRAP_SEED)
        return Estimate(iqm(matrix), len(matrix), low, high)
    if episodes is None:
        return Estimate(iqm(matrix), 1)
    return Estimate(float(matrix.mean()), 1, *wilson(*episodes), episodes=episodes)


def eval_estimate(evals: list[dict]) -> Estimate:
    """Success on one evaluation per seed."""
    ep = evals[0]["episodes"]
    return estimate(np.array([[e["success_rate"]] for e in evals]),
                    (sum(x["success"] for x in ep), len(ep)))


def evaluation_of(run: Record, task: str) -> dict:
    """A run's evaluation on ``task`` (evaluation protocols have one per task)."""
    return next(e for e in run.data["evaluations"] if e["task"] == task)


def groups(records: list[Record], protocol: str) -> Groups:
    """The rows of a protocol's table in :meth:`RowKey.order` (grouped by supervision), each
    with its runs in seed order."""
    out: Groups = {}
    for r in sorted(records, key=lambda r: (r.group.order(), r.seed)):
        if r.data["protocol"] == protocol:
            out.setdefault(r.group, []).append(r)
    return out


def transfer_standard(records: list[Record], runs: list[Record], train_steps: int) -> Cell:
    """The standard needle's 100-episode success (``paper-transfer``, else ``family-transfer``:
    both evaluate it first) of the checkpoints that ``runs`` ended with: the transfer file of
    the same agent, config, task and training seed, evaluated after ``train_steps``. "—"
    where none of the runs has one."""
    def ident(r: Record, steps: int) -> tuple:
        agent = r.data["agent"]
        return (agent["name"], agent["config_hash"], r.data["task"]["id"], r.seed, steps)

    transfer = {ident(r, r.data["agent"].get("trained_steps")): r
                for protocol in ("family-transfer", "paper-transfer") for r in records
                if r.data["protocol"] == protocol}  # paper-transfer's win where both exist
    found = [transfer[k] for k in (ident(r, train_steps) for r in runs) if k in transfer]
    if not found:
        return Cell("—")
    task = found[0].data["evaluations"][0]["task"]  # the protocol's first: the standard needle
    est = eval_estimate([evaluation_of(r, task) for r in found])
    return Cell(est.text() + (f" ({len(found)} of {len(runs)} runs)" if len(found) < len(runs)
                              else ""), est.value)


def task_matrix(runs: list[Record], tasks: tuple[str, ...]) -> np.ndarray:
    return np.array([[evaluation_of(r, t)["success_rate"] for t in tasks] for r in runs])


def curves(runs: list[Record]) -> tuple[np.ndarray, np.ndarray]:
    """(eval steps, success rate per seed and step)."""
    steps = np.array([e["step"] for e in runs[0].data["evaluations"]])
    return steps, np.array([[e["success_rate"] for e in r.data["evaluations"]] for r in runs])


def reference(rows: Groups, protocol: str, task: str) -> list[Record] | None:
    """The dreamerfd runs without overrides with the most seeds (ties: first preset by name);
    runs with overrides only where there are no others."""
    refs = [(key, runs) for key, runs in rows.items()
            if (key.protocol, key.task, key.agent) == (protocol, task, REFERENCE)]
    return max(refs, key=lambda kv: (not kv[0].overrides, len(kv[1])))[1] if refs else None


def improvement(runs: list[Record], ref: list[Record] | None,
                scores: Callable[[list[Record]], np.ndarray]) -> Cell:
    """P(a run of ``runs`` beats a run of the reference), from (seeds x tasks) scores."""
    if ref is None:
        return Cell("—")
    if runs is ref:
        return Cell("reference")
    x, y = scores(runs), scores(ref)
    p = probability_of_improvement(x, y)
    return Cell(f"{p:.2f} ({len(x)} vs {len(y)} seeds)", p)


def final(runs: list[Record]) -> np.ndarray:
    return np.array([[r.data["evaluations"][-1]["success_rate"]] for r in runs])


def steps_to_half(runs: list[Record]) -> Cell:
    """First evaluation step at which the IQM curve across seeds reaches 0.5."""
    steps, curve = curves(runs)
    agg = [iqm(curve[:, i]) for i in range(curve.shape[1])]
    hit = next((int(s) for s, v in zip(steps, agg) if v >= 0.5), None)
    reached = f" ({sum(bool((c >= 0.5).any()) for c in curve)}/{len(runs)} seeds reach 0.5)"
    if hit is None:
        return Cell("never" + reached, float("inf"))
    return Cell(f"{hit:,}{reached}", hit)


def replay_cell(runs: list[Record]) -> Cell:
    """``replay-verified k/k`` (episodes replayed from the runs' checkpoints, all matched;
    ``, r of n runs`` when some runs have no record; ``; d without a digest`` for files that
    name no checkpoint), or ``unverified``. Sorted by the share of verified runs."""
    done = [r.verification for r in runs if r.verification is not None]
    if not done:
        return Cell(UNVERIFIED, 0.0)
    k = sum(v["matched"] for v in done)
    part = "" if len(done) == len(runs) else f", {len(done)} of {len(runs)} runs"
    bare = sum(v["checkpoint"] is None for v in done)
    part += f"; {bare} without a digest" if bare else ""
    return Cell(f"replay-verified {k}/{k}{part}", len(done) / len(runs))


def mean_over_marks(runs: list[Record]) -> Cell:
    """Each run's success averaged over its evaluation marks, aggregated across seeds."""
    means = np.array([[np.mean([e["success_rate"] for e in r.data["evaluations"]])]
                      for r in runs])
    return estimate(means).cell()
