"""A needle from what a user names: a variant, a held-out shape or a mesh file.

:func:`make_needle` is the one lookup the environment uses; :func:`mesh_needle` turns a user's
mesh into a needle (its centreline from the skeleton of a voxelisation), with its work bounded
by :data:`MESH_LIMITS`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .heldout import HELDOUT, heldout_needle
from .needles import NAMED, Needle, _capsules, named_needle
from .skeleton import resample, skeleton, smooth, voxel_centres

_MIN_SPAN_MM, _MAX_SPAN_MM = 2.0, 40.0

#: Bounds on the work of loading a user mesh (each refused with a ValueError when exceeded).
MESH_LIMITS = {
    "file_bytes": 64 * 2**20,
    "triangles": 1_000_000,
    "surface_samples": 20_000_000,  # points sampled on the triangles to voxelise them
    "voxels": 500_000,  # filled voxels (the wire's volume / pitch^3)
}



def mesh_needle(path: str | os.PathLike) -> Needle:
    """A user needle mesh (any format trimesh reads, in millimetres, lying flat in x–y).

    The wire radius is half the mesh's height; the centreline is the skeleton of a voxelisation
    (:mod:`~needlebench.tasks.skeleton`), smoothed and resampled; collision pieces are capsules
    along it, as for generated needles. The mesh itself is the visual. The work is bounded
    (:data:`MESH_LIMITS`): a mesh past a limit is refused before anything large is allocated.
    """
    import trimesh

    p = Path(path)
    name = repr(str(p))
    if not p.is_file():
        raise ValueError(f"needle mesh {name} does not exist")
    size = p.stat().st_size
    if size > MESH_LIMITS["file_bytes"]:
        raise ValueError(f"needle mesh {name} is {size / 2**20:.0f} MiB; a needle mesh must be at "
                         f"most {MESH_LIMITS['file_bytes'] / 2**20:.0f} MiB")
    try:
        mesh = trimesh.load(p, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        # A file whose content is not what its suffix says can fail deep inside a loader (an
        # STL reader looking for a text encoder, say): say what the file is not.
        reason = "" if isinstance(exc, ImportError) else f": {exc}"
        raise ValueError(f"needle mesh {name} is not a readable {p.suffix or 'mesh'} file"
                         f"{reason}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"needle mesh {name} contains no triangles (is it a {p.suffix} mesh?)")
    if len(mesh.faces) > MESH_LIMITS["triangles"]:
        raise ValueError(f"needle mesh {name} has {len(mesh.faces)} triangles; at most "
                         f"{MESH_LIMITS['triangles']} are accepted")
    span = mesh.extents
    if not (_MIN_SPAN_MM <= span.max() <= _MAX_SPAN_MM) or not np.all(np.isfinite(span)):
        raise ValueError(
            f"needle mesh {name} spans {span.max():.3g} units; needlebench expects a needle "
            f"in millimetres between {_MIN_SPAN_MM:g} and {_MAX_SPAN_MM:g} mm long"
        )
    thickness = float(span[2])
    if thickness > 0.5 * span[:2].max():
        raise ValueError(
            f"needle mesh {name} is {thickness:.3g} mm tall for {span[:2].max():.3g} mm long; "
            "a needle must lie flat in the x-y plane"
        )
    radius = max(thickness / 2, 0.2)
    centres = voxel_centres(mesh.triangles, radius / 2, name, MESH_LIMITS["surface_samples"],
                            MESH_LIMITS["voxels"])
    if len(centres) < 4:
        raise ValueError(f"needle mesh {name} is too small to build collision pieces from")
    line = resample(smooth(skeleton(centres, radius / 2)), 48)
    offset = np.array([*line.mean(0)[:2], mesh.bounds[0, 2] + radius])
    line = line - offset
    line[:, 2] = 0.0
    return Needle(f"mesh:{p.name}", line, radius, _capsules(line, radius), str(p.resolve()),
                  tuple(-offset))


def make_needle(spec: str | os.PathLike) -> Needle:
    """A needle from a variant name, a held-out needle's name (:mod:`.heldout`) or a mesh
    path."""
    if isinstance(spec, str) and spec in NAMED:
        return named_needle(spec)
    if isinstance(spec, str) and spec in HELDOUT:
        return heldout_needle(spec)
    if isinstance(spec, (str, os.PathLike)) and Path(spec).suffix:
        return mesh_needle(spec)
    raise ValueError(f"unknown needle {spec!r}; choose one of {', '.join(NAMED)}, 'random', a "
                     f"held-out needle ({', '.join(HELDOUT)}) or a mesh path")
