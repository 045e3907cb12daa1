"""The paper's reported numbers: the only source of rows marked "reported, not reproduced here".

No submission can produce such a row: its names may not contain :data:`RESERVED` words.
"""

from __future__ import annotations

from ..protocols.specs import ROBUSTNESS_TASKS, TRANSFER_TASKS

MARKER = "(paper, reported, not reproduced here)"
RESERVED = ("reported", "reproduced")  # case-insensitive, anywhere in a submission's labels
TRAIN = (("DreamerfD", "0.80 (reported, standard needle)", 0.80),
         ("DreamerV2", "≈ 0 at 140k steps (reported)", 0.0))  # (agent, final success, sort key)
TRANSFER = dict(zip(TRANSFER_TASKS, (0.80, 0.84, 0.68, 0.77, 0.72)))
ROBUSTNESS = dict(zip(ROBUSTNESS_TASKS, (0.80, 0.78)))
