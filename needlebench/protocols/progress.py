"""A run's progress on the terminal: a tqdm bar and the run's phase lines."""

from __future__ import annotations

import logging
import sys
import time
from typing import Any, Callable


class Progress:
    """A tqdm bar (steps/s, last evaluation success, ETA) on a terminal, and the run's phase
    lines (``needlebench`` loggers: demonstrations, pretraining, training, evaluations), above
    the bar on a terminal and one per line without one."""

    def __init__(self, total: int, start: int, bar: bool, lines: bool) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, initial=start, unit="step", dynamic_ncols=True,
                        disable=not bar, smoothing=0.05)
        self.logger, self.handler = logging.getLogger("needlebench"), None
        if lines:
            write = tqdm.write if bar else (lambda m: print(m, file=sys.stderr, flush=True))
            self.handler = _Lines(write)
            self.level = self.logger.level
            self.logger.addHandler(self.handler)
            self.logger.setLevel(logging.INFO)

    def step(self, last_success: float | None) -> None:
        self.bar.update(1)
        if last_success is not None:
            self.bar.set_postfix(eval_success=f"{last_success:.2f}", refresh=False)

    def close(self) -> None:
        self.bar.close()
        if self.handler is not None:
            self.logger.removeHandler(self.handler)
            self.logger.setLevel(self.level)
            self.handler = None


class _Lines(logging.Handler):
    def __init__(self, write: Callable[[str], Any]) -> None:
        super().__init__(logging.INFO)
        self.write = write

    def emit(self, record: logging.LogRecord) -> None:
        self.write(f"[{time.strftime('%H:%M:%S')}] {record.getMessage()}")
