"""The task-level finite state machine: one table of states, rewards and termination.

Following the paper, every environment step ends in exactly one state:

==================  ========  ==========  =========  ==========================================
state               reward    terminated  truncated  when
==================  ========  ==========  =========  ==========================================
SUCCESS             +1        yes         no         needle grasped and lifted ≥ 6 mm
TIMEOUT             −0.1      no          yes        the horizon (100 steps) is reached
OUT_OF_WORKSPACE    −0.01     no          no         the move would leave the workspace (→ idle)
IN_PROGRESS         −0.001    no          no         otherwise
==================  ========  ==========  =========  ==========================================

Priority is top to bottom: a success on the last step is a success, and a guarded move on the
last step is a timeout.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

LIFT_SUCCESS_MM = 6.0
HORIZON = 100


class FSMState(IntEnum):
    IN_PROGRESS = 0
    OUT_OF_WORKSPACE = 1
    SUCCESS = 2
    TIMEOUT = 3


@dataclass(frozen=True)
class Outcome:
    state: FSMState
    reward: float
    terminated: bool
    truncated: bool


OUTCOMES = {
    FSMState.SUCCESS: Outcome(FSMState.SUCCESS, 1.0, True, False),
    FSMState.TIMEOUT: Outcome(FSMState.TIMEOUT, -0.1, False, True),
    FSMState.OUT_OF_WORKSPACE: Outcome(FSMState.OUT_OF_WORKSPACE, -0.01, False, False),
    FSMState.IN_PROGRESS: Outcome(FSMState.IN_PROGRESS, -0.001, False, False),
}


def transition(
    grasped: bool, lift_mm: float, out_of_workspace: bool, step: int, horizon: int = HORIZON
) -> Outcome:
    """The outcome of the step numbered ``step`` (1-based) of an episode."""
    if grasped and lift_mm >= LIFT_SUCCESS_MM:
        return OUTCOMES[FSMState.SUCCESS]
    if step >= horizon:
        return OUTCOMES[FSMState.TIMEOUT]
    if out_of_workspace:
        return OUTCOMES[FSMState.OUT_OF_WORKSPACE]
    return OUTCOMES[FSMState.IN_PROGRESS]
