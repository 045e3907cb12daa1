"""Sweeps: agent × task × seed grids as Ray tasks over the protocol runner.

``grid`` checks and names the jobs, ``worker`` is what a Ray task runs (the runner's ``train``
or ``evaluate_checkpoint``), ``driver`` launches and follows them, ``cli`` is
``needlebench sweep``. Ray (the ``[sweep]`` extra) is imported only when a sweep runs.
"""

from .driver import SweepResult, run_sweep, submit_new
from .grid import Grid, Job, parse_seeds, read_grid

__all__ = ["Grid", "Job", "SweepResult", "parse_seeds", "read_grid", "run_sweep", "submit_new"]
