"""Whether an episode record is one the task can produce, from the task FSM's own reward table.

:func:`needlebench.tasks.fsm.transition` gives every step one outcome, by priority SUCCESS >
TIMEOUT > OUT_OF_WORKSPACE > IN_PROGRESS, and the env ends an episode only on SUCCESS
(terminated) or TIMEOUT (truncated, on step ``horizon`` and only there). So an episode of
``length`` steps:

- ends in its outcome: a success gets the SUCCESS reward on its last step (even on step
  ``horizon`` or on a guarded move), a failure the TIMEOUT reward on step ``horizon``;
- is a success of ``1 <= length <= horizon`` steps, or a failure of exactly ``horizon``;
- gets OUT_OF_WORKSPACE or IN_PROGRESS on each of its ``length - 1`` earlier steps, so with
  ``k`` of them guarded, ``return = final + (length-1-k)·IN_PROGRESS + k·OUT_OF_WORKSPACE``
  for an integer ``0 <= k <= length - 1``, within :data:`RETURN_TOL`.

With the table's rewards (+1, −0.1, −0.01, −0.001) and a horizon of 100 this makes a
success's return at least 0.01 and a failure's at most −0.199: success ⇔ return > 0.

Importing this imports :mod:`needlebench`, which registers the tasks (PyBullet is loaded).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..tasks import fsm

#: How far a recorded return may be from a reachable one: the runner rounds returns to 6
#: decimals (``round(total, 6)``, at most 5e-7 off); reachable returns are 0.009 apart.
RETURN_TOL = 1e-6


def _reward(state: fsm.FSMState) -> float:
    return fsm.OUTCOMES[state].reward


def episode_problem(episode: Mapping[str, Any], horizon: int = fsm.HORIZON) -> str | None:
    """Why ``episode`` (``success``, ``return``, ``length``) cannot come from the task; None
    if it can. ``horizon`` is the task's (its env's ``horizon``, :data:`fsm.HORIZON`)."""
    success, ret, length = episode["success"], float(episode["return"]), episode["length"]
    kind = "success" if success else "failure"
    if not 1 <= length <= horizon:
        return f"a {kind} of length {length}: episodes last 1 to {horizon} steps"
    if not success and length != horizon:
        return (f"a failure of length {length}: an episode that does not succeed times out on "
                f"step {horizon}")
    final = _reward(fsm.FSMState.SUCCESS if success else fsm.FSMState.TIMEOUT)
    step, guarded = _reward(fsm.FSMState.IN_PROGRESS), _reward(fsm.FSMState.OUT_OF_WORKSPACE)
    lo, hi = sorted((final + (length - 1) * guarded, final + (length - 1) * step))
    if not lo - RETURN_TOL <= ret <= hi + RETURN_TOL:
        return (f"a {kind} of length {length} returns {round(lo, 6)} .. {round(hi, 6)}, "
                f"not {episode['return']}")
    diff = guarded - step
    k = round((ret - final - (length - 1) * step) / diff) if diff else 0
    k = min(max(k, 0), length - 1)
    nearest = final + (length - 1 - k) * step + k * guarded
    if abs(nearest - ret) > RETURN_TOL:
        return (f"return {episode['return']} is not reachable by a {kind} of length {length} "
                f"({final:g} on its last step, {step:g} or {guarded:g} on each other; nearest "
                f"{round(nearest, 6)})")
    return None
