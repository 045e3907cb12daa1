"""What one Ray task does: call the runner with the job (no other training path).

The results file comes back as text, so the driver writes it into its own ``out`` whichever
node ran the job; checkpoints stay in the worker's ``out`` (shared storage on a cluster). An
evaluation job spreads its episodes over as many worker processes as it has CPUs, one torch
thread each (:mod:`~needlebench.protocols.parallel`: the same file as one process writes).
"""

from __future__ import annotations

import socket
from pathlib import Path

from .grid import Job


def run_job(job: Job, out: str, device: str | None, threads: int, board=None,
            checkpoint_every: int | None = None) -> dict:
    """Run ``job`` with the runner; returns the results file's name, text, node and attempt
    (counted by ``board``, 1 without one)."""
    node = socket.gethostname()
    attempt = 1
    if board is not None:
        import ray

        attempt = ray.get(board.started.remote(job.name, node))
    from ..protocols import runner
    from ..protocols.run_dir import RunDir, RunOptions

    if job.evaluation is None:
        path = runner.train(job.agent, job.task, job.train_protocol, job.seed, out,
                            preset=job.preset, progress=False,
                            options=RunOptions(device, threads, checkpoint_every))
    else:
        path = runner.evaluate_checkpoint(RunDir(Path(out) / job.run_name).checkpoint,
                                          job.evaluation, out, device=device, threads=1,
                                          workers=threads, trust_code=True)  # the grid names it
    return {"file": path.name, "text": path.read_text(), "node": node, "attempt": attempt}
