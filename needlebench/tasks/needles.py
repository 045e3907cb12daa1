"""Needle geometry: the named variants, the procedural sampler and user meshes.

A needle is described by its wire centreline (points in the needle's own frame, millimetres,
lying flat in the x–y plane and centred on the origin), the wire radius, and its collision
pieces: a compound of small convex shapes along the wire (capsules, for user meshes along
the skeleton of a voxelisation). Visual meshes are swept tubes built with trimesh
and cached on disk, so nothing binary lives in git.

Variants (all millimetres):

============  ======================================================================
standard      circular arc of 219° (radius ≈ 7.5 mm): ≈ 16 × 11 mm footprint, 1.0 mm wire
small         standard × 0.75 (wire too)
large         standard × 1.3 (wire too)
irregular1    "J" hook: a straight 10 mm shank ending in a 180° arc of radius 5 mm
              (centreline), 1.0 mm wire
irregular2    "S" wave: one sine period, 15 mm long, 10 mm peak to peak (centreline),
              1.0 mm wire
============  ======================================================================

The ``random`` sampler (:func:`sample_needle`) draws a family (arc, J, S) and its size from
:data:`RANDOM_RANGES`. Shapes of other families, for evaluation only, are in :mod:`.heldout`;
user meshes and the lookup of a needle by name are in :mod:`.needle_spec`.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_path

#: The named needles: name -> (its shape's family, as :func:`_shape` draws it; its size against
#: the standard's 16 × 11 mm footprint, wire included). Each is a task id's needle
#: (:mod:`~needlebench.tasks.registry`); its description is this module's table.
NAMED: dict[str, tuple[str, float]] = {
    "standard": ("arc", 1.0),
    "small": ("arc", 0.75),
    "large": ("arc", 1.3),
    "irregular1": ("j", 1.0),
    "irregular2": ("s", 1.0),
}

#: Ranges the procedural ``random`` needle is drawn from (uniform).
RANDOM_RANGES = {
    "family": ("arc", "j", "s"),
    "scale": (0.7, 1.35),  # applied to the standard-size shape, wire included
    "arc_degrees": (150.0, 240.0),  # arc family only
    "wire_diameter_mm": (0.8, 1.2),  # before scaling
}

@dataclass(frozen=True)
class Piece:
    """One convex collision piece in the needle frame (mm)."""

    kind: str  # "capsule" (along local z): generated and user needles alike
    radius: float
    length: float  # capsule cylinder length
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]  # x, y, z, w


@dataclass(frozen=True)
class Needle:
    """Geometry of one needle, in millimetres, in a frame centred on its centreline."""

    name: str
    centreline: np.ndarray  # (N, 3) points along the wire
    wire_radius: float
    pieces: tuple[Piece, ...]
    mesh_path: str | None = None  # visual mesh (OBJ, mm); None: draw the pieces
    mesh_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # mesh origin in needle frame
    tangents: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = self.centreline
        t = np.gradient(pts, axis=0)
        t /= np.linalg.norm(t, axis=1, keepdims=True) + 1e-12
        object.__setattr__(self, "tangents", t)

    @property
    def footprint(self) -> tuple[float, float]:
        """Bounding-box size (x, y) of the wire, including its thickness."""
        span = self.centreline[:, :2].max(0) - self.centreline[:, :2].min(0)
        return float(span[0] + 2 * self.wire_radius), float(span[1] + 2 * self.wire_radius)

    @property
    def arc_length(self) -> np.ndarray:
        """Cumulative length along the centreline at each point."""
        seg = np.linalg.norm(np.diff(self.centreline, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])


# ---------------------------------------------------------------- centrelines


def _arc(radius: float, degrees: float, n: int = 48) -> np.ndarray:
    half = np.radians(degrees) / 2
    a = np.linspace(-half, half, n) + np.pi / 2
    return np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)


def _j_hook(shank: float = 10.0, radius: float = 5.0, n: int = 48) -> np.ndarray:
    line = np.stack([np.linspace(-shank, 0, n // 3, endpoint=False), np.zeros(n // 3)], 1)
    a = np.linspace(-np.pi / 2, np.pi / 2, n - n // 3)
    hook = np.stack([radius * np.cos(a), radius * (1 + np.sin(a))], 1)
    return np.concatenate([line, hook])


def _s_wave(length: float = 15.0, height: float = 10.0, n: int = 48) -> np.ndarray:
    # Sample uniformly in arc length so collision pieces are evenly spaced.
    x = np.linspace(0, length, 1000)
    y = height / 2 * np.sin(2 * np.pi * x / length)
    s = np.concatenate([[0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    si = np.linspace(0, s[-1], n)
    return np.stack([np.interp(si, s, x), np.interp(si, s, y)], 1)


def _fit_box(xy: np.ndarray, box: tuple[float, float]) -> np.ndarray:
    """Scale a 2-D centreline uniformly so its extent fits ``box`` (inner, without wire)."""
    span = xy.max(0) - xy.min(0)
    return xy * min(box[0] / span[0], box[1] / span[1] if span[1] > 0 else np.inf)


def _centred(xy: np.ndarray) -> np.ndarray:
    pts = np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)
    return pts - pts.mean(axis=0)


# ---------------------------------------------------------------- pieces and meshes


def _capsules(pts: np.ndarray, radius: float, every: int = 3) -> tuple[Piece, ...]:
    """Capsules joining every ``every``-th centreline point."""
    idx = list(range(0, len(pts), every))
    if idx[-1] != len(pts) - 1:
        idx.append(len(pts) - 1)
    pieces = []
    for i, j in zip(idx[:-1], idx[1:]):
        a, b = pts[i], pts[j]
        d = b - a
        length = float(np.linalg.norm(d))
        pieces.append(Piece("capsule", radius, length, tuple((a + b) / 2), _quat_z_to(d / length)))
    return tuple(pieces)


def _quat_z_to(v: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) rotating +z onto unit vector ``v``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, v)
    s = np.linalg.norm(axis)
    c = float(np.dot(z, v))
    if s < 1e-9:
        return (0.0, 0.0, 0.0, 1.0) if c > 0 else (1.0, 0.0, 0.0, 0.0)
    half = np.arctan2(s, c) / 2
    ax = axis / s * np.sin(half)
    return (float(ax[0]), float(ax[1]), float(ax[2]), float(np.cos(half)))


def cache_dir() -> Path:
    """Where generated meshes live (``$NEEDLEBENCH_CACHE`` or ``~/.cache/needlebench``)."""
    root = os.environ.get("NEEDLEBENCH_CACHE") or Path.home() / ".cache" / "needlebench"
    path = Path(root) / "needles"
    path.mkdir(parents=True, exist_ok=True)
    return path


def tube_mesh(pts: np.ndarray, radius: float, sections: int = 12):
    """A closed swept tube along ``pts`` (a ``trimesh.Trimesh``, millimetres)."""
    import trimesh

    n = len(pts)
    t = np.gradient(pts, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(t, up)
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    normal = np.cross(side, t)
    ang = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    ring = np.cos(ang)[None, :, None] * side[:, None] + np.sin(ang)[None, :, None] * normal[:, None]
    verts = (pts[:, None] + radius * ring).reshape(-1, 3)
    faces = []
    for i in range(n - 1):
        for k in range(sections):
            a, b = i * sections + k, i * sections + (k + 1) % sections
            c, d = a + sections, b + sections
            faces += [[a, c, b], [b, c, d]]
    caps = [len(verts), len(verts) + 1]
    verts = np.vstack([verts, pts[0], pts[-1]])
    last = (n - 1) * sections
    for k in range(sections):
        faces.append([caps[0], k, (k + 1) % sections])
        faces.append([caps[1], last + (k + 1) % sections, last + k])
    return trimesh.Trimesh(verts, np.array(faces), process=False)


def _cached_mesh(name: str, pts: np.ndarray, radius: float) -> str:
    key = hashlib.sha256(np.round(pts, 6).tobytes() + repr(radius).encode()).hexdigest()[:12]
    path = cache_dir() / f"{name}-{key}.obj"
    if not path.exists():
        with atomic_path(path) as tmp:
            tube_mesh(pts, radius).export(tmp, file_type="obj")
    return str(path)


def _from_centreline(name: str, xy: np.ndarray, radius: float, mesh: bool = True) -> Needle:
    pts = _centred(xy)
    mesh_path = _cached_mesh(name, pts, radius) if mesh else None
    return Needle(name, pts, radius, _capsules(pts, radius), mesh_path)


# ---------------------------------------------------------------- public constructors

_STANDARD_WIRE = 0.5  # radius, mm
_INNER_BOX = (16.0 - 2 * _STANDARD_WIRE, 11.0 - 2 * _STANDARD_WIRE)


def _shape(family: str, arc_degrees: float = 219.0) -> np.ndarray:
    if family == "arc":
        return _arc(1.0, arc_degrees)
    if family == "j":
        return _j_hook()
    if family == "s":
        return _s_wave()
    raise ValueError(f"unknown needle family {family!r}")


def named_needle(name: str) -> Needle:
    """One of :data:`NAMED`; the standard arc fits a 16 × 11 mm footprint."""
    if name not in NAMED:
        raise ValueError(f"unknown needle {name!r}; choose one of {', '.join(NAMED)} or a mesh path")
    family, scale = NAMED[name]
    xy = _fit_box(_shape(family), _INNER_BOX)
    # Scale the footprint including the wire, so "large" is 1.3× the standard's outline.
    return _from_centreline(name, xy * scale, _STANDARD_WIRE * scale)


def sample_needle(rng: np.random.Generator) -> Needle:
    """A procedural needle drawn from :data:`RANDOM_RANGES` (no mesh file: drawn from pieces)."""
    r = RANDOM_RANGES
    family = r["family"][int(rng.integers(len(r["family"])))]
    scale = float(rng.uniform(*r["scale"]))
    arc = float(rng.uniform(*r["arc_degrees"]))
    wire = float(rng.uniform(*r["wire_diameter_mm"])) / 2
    xy = _fit_box(_shape(family, arc), _INNER_BOX) if family != "arc" else _arc(8.0, arc)
    return _from_centreline(f"random-{family}", xy * scale, wire * scale, mesh=False)
