"""Held-out needles: shapes of families that no task and no ``random`` draw produces.

Built procedurally from the constants below, as the named needles are (centreline → capsules
and a cached tube mesh, :func:`~needlebench.tasks.needles._from_centreline`). The ``random``
sampler (:data:`~needlebench.tasks.needles.RANDOM_RANGES`) draws circular arcs of 150–240°
with radius 5.6–10.8 mm, "J" hooks whose shank is twice the hook's radius, and one-period
"S" waves, with a wire radius 0.013–0.028 times the wire's length; each needle here is
outside all three (``tests/test_heldout.py`` measures it). Millimetres; the footprint
includes the wire; wire: its diameter.

================  =========================================================  ===========  ====
name              centreline                                                 footprint    wire
================  =========================================================  ===========  ====
heldout-straight  straight, 14 mm long (no curvature at all)                 15.0 × 1.0   1.0
heldout-compound  two tangent arcs bending the same way: 100° of radius      14.3 × 14.0  1.0
                  4 mm, then 100° of radius 10 mm (curvature steps 2.5×,
                  never zero)
heldout-arc300    circular arc of 300° (5/6 of a circle), radius 6 mm        13.0 × 12.2  1.0
heldout-shallow   circular arc of 90°, radius 14 mm (19.8 mm chord, 4.1 mm   20.8 × 5.1   1.0
                  sagitta)
heldout-hook      short thick hook: a 3 mm shank, then a 180° arc of radius  7.6 × 7.6    1.6
                  3 mm
================  =========================================================  ===========  ====
"""

from __future__ import annotations

import numpy as np

from .needles import Needle, _arc, _from_centreline, _j_hook

#: name → its task id's part (``NeedlePick-Heldout-<part>-v0``); the shapes are :data:`SHAPES`.
HELDOUT = {"heldout-straight": "Straight", "heldout-compound": "Compound",
           "heldout-arc300": "Arc300", "heldout-shallow": "Shallow", "heldout-hook": "Hook"}

_N = 48  # centreline points, as the named needles


def _straight(length: float, n: int = _N) -> np.ndarray:
    return np.stack([np.linspace(-length / 2, length / 2, n), np.zeros(n)], axis=1)


def _compound(arcs: tuple[tuple[float, float], ...], n: int = _N, fine: int = 100
              ) -> np.ndarray:
    """Tangent-continuous arcs ``(radius, degrees)`` bending the same way, ``n`` points evenly
    spaced along the wire (integrated on a grid ``fine`` times finer)."""
    lengths = np.array([r * np.radians(d) for r, d in arcs])
    s = np.linspace(0.0, lengths.sum(), (n - 1) * fine + 1)
    piece = np.minimum(np.searchsorted(np.cumsum(lengths), s, side="right"), len(arcs) - 1)
    curvature = 1.0 / np.array([r for r, _ in arcs])[piece]
    heading = _integral(curvature, s)
    xy = np.stack([_integral(np.cos(heading), s), _integral(np.sin(heading), s)], axis=1)
    return xy[::fine]


def _integral(f: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Cumulative trapezoidal integral of ``f`` over ``s``, starting at 0."""
    return np.concatenate([[0.0], np.cumsum((f[1:] + f[:-1]) / 2 * np.diff(s))])


#: name → (centreline in the x–y plane, mm; wire radius, mm).
SHAPES: dict[str, tuple[np.ndarray, float]] = {
    "heldout-straight": (_straight(14.0), 0.5),
    "heldout-compound": (_compound(((4.0, 100.0), (10.0, 100.0))), 0.5),
    "heldout-arc300": (_arc(6.0, 300.0), 0.5),
    "heldout-shallow": (_arc(14.0, 90.0), 0.5),
    "heldout-hook": (_j_hook(shank=3.0, radius=3.0), 0.8),
}


def heldout_needle(name: str) -> Needle:
    """One of :data:`HELDOUT` (with its cached visual mesh)."""
    if name not in SHAPES:
        raise ValueError(f"unknown held-out needle {name!r}; choose one of {', '.join(SHAPES)}")
    xy, wire = SHAPES[name]
    return _from_centreline(name, xy, wire)
