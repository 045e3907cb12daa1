"""What a command checks and sets before it runs: the task and seed, the torch device, threads."""

from __future__ import annotations

from typing import Any

from ..tasks.registry import TASKS


def check_task_and_seed(task: str, seed: Any) -> None:
    """Refuse a task id that is not needlebench's (``needlebench list``) and a seed outside
    [0, 2**31)."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r} (see `needlebench list`)")
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**31:
        raise ValueError(f"seed must be an integer in [0, 2**31), got {seed!r}")


def check_device(device: str | None) -> None:
    """Refuse a torch device that does not parse or is not present on this machine."""
    if device is None:
        return
    import torch

    try:
        kind = torch.device(device).type
    except (RuntimeError, TypeError):
        raise ValueError(f"unknown torch device {device!r} (e.g. cpu, cuda, cuda:1)") from None
    if kind == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {device!r} asked for, but CUDA is not available here")
    if kind == "mps" and not torch.backends.mps.is_available():
        raise ValueError(f"device {device!r} asked for, but MPS is not available here")
    if kind not in ("cpu", "cuda", "mps"):
        raise ValueError(f"device {device!r} is not supported (cpu, cuda or mps)")


def set_threads(threads: int | None) -> None:
    """Torch's CPU threads in this process (None: torch's own)."""
    if threads is not None:
        import torch

        torch.set_num_threads(threads)
