"""What ran a results file: hardware, versions and the git state of the code."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from ..version import __version__


def _git() -> dict:
    root = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                text=True, timeout=10).stdout.strip() or None
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                    cwd=root, capture_output=True, text=True,
                                    timeout=10).stdout.strip()) if commit else None
    except (OSError, subprocess.SubprocessError):
        commit, dirty = None, None
    return {"commit": commit, "dirty": dirty}


def _cpu_model() -> str | None:
    """The CPU's model name (Linux /proc/cpuinfo; platform.processor() is often empty)."""
    try:
        for line in Path("/proc/cpuinfo").read_text(errors="replace").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()[:64] or None
    except OSError:
        pass
    return platform.processor()[:64] or None


def environment() -> dict[str, Any]:
    """Hardware, versions and git state for a results file."""
    try:
        import torch

        torch_version = torch.__version__
        gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
        simd = torch.backends.cpu.get_cpu_capability()
    except ImportError:
        torch_version, gpu, simd = None, None, None
    return {
        # cpu_model and torch_cpu_capability (torch's SIMD kernels: AVX2, AVX512, ...) explain
        # why a seed repeats bit for bit on one machine but not on another.
        "hardware": {"machine": platform.machine(), "processor": platform.processor(),
                     "cpu_model": _cpu_model(), "torch_cpu_capability": simd,
                     "cpu_count": os.cpu_count(), "gpu": gpu},
        "versions": {"python": platform.python_version(), "needlebench": __version__,
                     "torch": torch_version},
        "git": _git(),
    }
