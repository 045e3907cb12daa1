"""Protocols are data: one keyword-only frozen dataclass instance per protocol id.

A protocol's description is generated from its fields (and its ``note``: what they cannot
say); an evaluation protocol with a ``board`` title has its own leaderboard section.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ..seeds import eval_seeds
from ..tasks.registry import HELDOUT_TASKS, NOISE_LEVELS, task_id, version_of, versioned

#: The paper's five needles (named here: a needle added to the tasks changes no protocol).
TRANSFER_TASKS = tuple(task_id(name) for name in ("Standard", "Small", "Large", "Irregular1",
                                                  "Irregular2"))
FAMILY_TASKS = TRANSFER_TASKS + tuple(HELDOUT_TASKS)  # the paper's needles, then held-out ones
ROBUSTNESS_TASKS = (task_id("Standard"), *(task_id("Standard", noise) for noise in NOISE_LEVELS))


def _k(steps: int) -> str:
    """``140000`` as ``140k``; below a thousand as it is."""
    return f"{steps // 1000}k" if steps >= 1000 and steps % 1000 == 0 else str(steps)


@dataclass(frozen=True, kw_only=True)
class Protocol:
    """``train_steps`` 0: an evaluation of a trained checkpoint on ``eval_tasks`` (as -v0 ids;
    :meth:`tasks_for`); else training, evaluated every ``eval_every`` env steps, with
    ``demo_steps`` demonstration steps for agents that use demos and the agents' ``preset`` by
    default. ``note``: what the description says besides the numbers; ``board``: the title of
    its leaderboard section (evaluation protocols), ``labels`` its columns (default: the
    tasks')."""

    id: str
    eval_episodes: int
    train_steps: int = 0
    eval_every: int = 0
    demo_steps: int = 0
    eval_tasks: tuple[str, ...] = ()
    preset: str | None = None
    note: str = ""
    board: str | None = None
    labels: tuple[str, ...] = ()

    @property
    def trains(self) -> bool:
        return self.train_steps > 0

    @property
    def description(self) -> str:
        """What it runs, from its fields (``needlebench list``, the docs)."""
        if self.trains:
            what = (f"{_k(self.train_steps)} steps, {self.eval_episodes} evaluation episodes every "
                    f"{_k(self.eval_every)}, {_k(self.demo_steps)} demo steps")
            what += f", the agents' `{self.preset}` preset" if self.preset else ""
            return f"{self.note}: {what}" if self.note else what
        tasks = "the standard needle" if len(self.eval_tasks) == 1 else f"{len(self.eval_tasks)} tasks"
        each = " each" if len(self.eval_tasks) > 1 else ""
        what = f"a trained checkpoint on {tasks}, {self.eval_episodes} episodes{each}"
        return f"{what}: {self.note}" if self.note else what

    def eval_steps(self) -> list[int]:
        """The env steps at which a training protocol evaluates."""
        return list(range(self.eval_every, self.train_steps + 1, self.eval_every))

    def begins(self, longer: Protocol) -> bool:
        """Whether this protocol's run is the beginning of ``longer``'s: both train, with the
        same marks, evaluation episodes and demonstrations, this one no longer."""
        return (self.trains and longer.trains and self.eval_every == longer.eval_every
                and self.eval_episodes == longer.eval_episodes
                and self.demo_steps == longer.demo_steps
                and self.train_steps <= longer.train_steps)

    def tasks_for(self, task: str) -> tuple[str, ...]:
        """An evaluation-only protocol's tasks in the version of ``task`` (the training task):
        a checkpoint trained on a ``-v1`` task is evaluated on ``-v1`` tasks."""
        return tuple(versioned(t, version_of(task)) for t in self.eval_tasks)

    def eval_seeds(self, train_seed: int) -> list[int]:
        """The same evaluation episodes at every mark, distinct per training seed."""
        return eval_seeds(train_seed, self.eval_episodes)

    def to_dict(self) -> dict:
        return asdict(self)


PROTOCOLS: dict[str, Protocol] = {p.id: p for p in (
    Protocol(id="paper-train", note="the paper", train_steps=140_000, eval_every=2_000,
             eval_episodes=20, demo_steps=8_000),
    Protocol(id="paper-early", note="the first 6k steps of paper-train (the authors' curve there: "
             "leaderboard.reported)", train_steps=6_000, eval_every=2_000, eval_episodes=20,
             demo_steps=8_000),
    Protocol(id="paper-transfer", note="the paper's five needles", eval_episodes=100,
             eval_tasks=TRANSFER_TASKS, board="Transfer (paper-transfer)"),
    Protocol(id="family-transfer", note="the five paper needles and every held-out needle "
             "family (tasks.heldout)", eval_episodes=100, eval_tasks=FAMILY_TASKS,
             board="Transfer to held-out needle families (family-transfer)"),
    Protocol(id="paper-robustness", note="depth noise 0, 0.1, 0.5", eval_episodes=100,
             eval_tasks=ROBUSTNESS_TASKS, board="Robustness to depth noise (paper-robustness)",
             labels=("noise 0", "noise 0.1", "noise 0.5")),
    Protocol(id="quick-train", note="CPU-sized", train_steps=20_000, eval_every=2_000,
             eval_episodes=10, demo_steps=8_000),
    Protocol(id="smoke-eval", note="an evaluation end to end in seconds (or of a callable)",
             eval_episodes=3, eval_tasks=(task_id("Standard"),)),
    Protocol(id="smoke", note="the pipeline end to end in about a minute on a CPU",
             train_steps=400, eval_every=200, eval_episodes=3, demo_steps=300, preset="smoke"),
)}
"""Every protocol by id (the table on the site's protocols page is generated from it)."""


def get_protocol(protocol_id: str) -> Protocol:
    """The protocol of that id (:data:`PROTOCOLS`); an unknown id raises :class:`ValueError`
    naming the known ones."""
    if protocol_id not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol_id!r}; choose one of {', '.join(PROTOCOLS)}")
    return PROTOCOLS[protocol_id]
