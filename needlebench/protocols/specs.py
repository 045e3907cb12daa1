"""Protocols are data: one frozen dataclass instance per protocol id."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ..seeds import eval_seeds
from ..tasks.registry import HELDOUT_TASKS, version_of, versioned

TRANSFER_TASKS = tuple(f"NeedlePick-{n}-v0" for n in
                       ("Standard", "Small", "Large", "Irregular1", "Irregular2"))
FAMILY_TASKS = TRANSFER_TASKS + tuple(HELDOUT_TASKS)  # the paper's needles, then held-out ones
ROBUSTNESS_TASKS = ("NeedlePick-Standard-v0", "NeedlePick-Standard-Noise10-v0",
                    "NeedlePick-Standard-Noise50-v0")


@dataclass(frozen=True)
class Protocol:
    id: str
    description: str
    train_steps: int  # 0: evaluation of a trained checkpoint only
    eval_every: int  # evaluate after every this many env steps (training protocols)
    eval_episodes: int
    demo_steps: int = 0  # demonstration steps prefilled for agents that use demos
    eval_tasks: tuple[str, ...] = ()  # evaluation-only protocols: these tasks (as -v0 ids; tasks_for)
    preset: str | None = None  # the agent preset run by default, by agents that have one

    @property
    def trains(self) -> bool:
        return self.train_steps > 0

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
    Protocol("paper-train", "the paper: 140k steps, 20 evaluation episodes every 2k, 8k demo "
             "steps", 140_000, 2_000, 20, 8_000),
    Protocol("paper-early", "the first 6k steps of paper-train: 20 evaluation episodes at 2k, "
             "4k and 6k, 8k demo steps (the authors' curve reads 0.095, 0.20, 0.10 there)",
             6_000, 2_000, 20, 8_000),
    Protocol("paper-transfer", "a trained checkpoint on five needles, 100 episodes each",
             0, 0, 100, eval_tasks=TRANSFER_TASKS),
    Protocol("family-transfer", "a trained checkpoint on the five paper needles and every "
             "held-out needle family (tasks.heldout), 100 episodes each", 0, 0, 100,
             eval_tasks=FAMILY_TASKS),
    Protocol("paper-robustness", "a trained checkpoint at depth noise 0, 0.1, 0.5, 100 "
             "episodes each", 0, 0, 100, eval_tasks=ROBUSTNESS_TASKS),
    Protocol("quick-train", "CPU-sized: 20k steps, 10 evaluation episodes every 2k, 8k demo "
             "steps", 20_000, 2_000, 10, 8_000),
    Protocol("smoke-eval", "a trained checkpoint (or a callable) on the standard needle, 3 "
             "episodes: an evaluation end to end in seconds", 0, 0, 3,
             eval_tasks=("NeedlePick-Standard-v0",)),
    Protocol("smoke", "the pipeline end to end in about a minute on a CPU: 400 steps, 3 episodes "
             "every 200, 300 demo steps, the agents' `smoke` preset", 400, 200, 3, 300,
             preset="smoke"),
)}


def get_protocol(protocol_id: str) -> Protocol:
    if protocol_id not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol_id!r}; choose one of {', '.join(PROTOCOLS)}")
    return PROTOCOLS[protocol_id]
