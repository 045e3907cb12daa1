"""The task's spaces as plain numbers (no simulator): its 9 actions and the internal idle,
the step sizes and workspace they act in, the jaw's geometry, and the ``state``
observation's fields with their bounds. Importing it starts no PyBullet, so replays and
agents can use it alone."""

from __future__ import annotations

import numpy as np

WORKSPACE_MM = np.array([[-20.0, 20.0], [-30.0, 30.0], [0.0, 30.0]])  # 40 × 60 × 30
STEP_MM, STEP_YAW = 2.0, np.radians(10.0)
JAW_LENGTH_MM = 10.0
JAW_OPEN_RAD = np.radians(22.5)  # each jaw; 45° between them

#: The names of the 9 actions of ``Discrete(9)``, by index.
ACTION_NAMES = ("x-", "x+", "y-", "y+", "z-", "z+", "yaw-", "yaw+", "toggle_jaw")
N_ACTIONS = len(ACTION_NAMES)
X_MINUS, X_PLUS, Y_MINUS, Y_PLUS, Z_MINUS, Z_PLUS, YAW_MINUS, YAW_PLUS, TOGGLE = range(N_ACTIONS)
#: The internal idle action: outside the action space (see :meth:`NeedlePickEnv.idle_next_step`);
#: agents that model executed actions (DreamerfD, the demonstrations) encode idle as 9.
IDLE = N_ACTIONS

# (dx, dy, dz, dyaw, toggle) per action, then idle.
ACTIONS = np.array(
    [
        [-STEP_MM, 0, 0, 0, 0], [STEP_MM, 0, 0, 0, 0],
        [0, -STEP_MM, 0, 0, 0], [0, STEP_MM, 0, 0, 0],
        [0, 0, -STEP_MM, 0, 0], [0, 0, STEP_MM, 0, 0],
        [0, 0, 0, -STEP_YAW, 0], [0, 0, 0, STEP_YAW, 0],
        [0, 0, 0, 0, 1],
        [0, 0, 0, 0, 0],
    ]
)
# name: (low, high); values are clipped to these bounds.
STATE_FIELDS = {
    "tip_x_mm": (-20, 20), "tip_y_mm": (-30, 30), "tip_z_mm": (0, 30),
    "sin_yaw": (-1, 1), "cos_yaw": (-1, 1), "jaw_closed": (0, 1), "grasped": (0, 1),
    "needle_x_mm": (-100, 100), "needle_y_mm": (-100, 100), "needle_z_mm": (-10, 60),
    "needle_qx": (-1, 1), "needle_qy": (-1, 1), "needle_qz": (-1, 1), "needle_qw": (-1, 1),
    "lift_mm": (-20, 60), "fsm_state": (0, 3), "time_fraction": (0, 1),
}


def clutch_engaged(step: int, h_clutch: int) -> bool:
    """Whether the Virtual Clutch holds back the action at episode step ``step`` (0-based):
    the one rule, used by the wrapper and by whatever records the executed actions."""
    return step < h_clutch
