"""Centrelines of user needle meshes: a bounded voxelisation and its skeleton (millimetres)."""

from __future__ import annotations

import numpy as np


def voxel_centres(tri: np.ndarray, pitch: float, name: str, max_samples: float,
                  max_voxels: int) -> np.ndarray:
    """Centres of the voxels (edge ``pitch``) inside the surface of triangles ``tri`` (F, 3, 3).

    Each triangle is sampled on a barycentric grid of 2^k divisions per side, fine enough that
    neighbouring samples are at most ``pitch / 2`` apart (a superset of the points of trimesh's
    subdivision voxeliser, without building its subdivided mesh); the hit voxels are filled
    (holes closed) and their centres returned in lexicographic grid order. Refused past
    ``max_samples`` samples or ``max_voxels`` filled voxels.
    """
    from scipy import ndimage

    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    levels = np.ceil(np.log2(np.maximum(edges / (pitch / 2), 1.0))).astype(int)
    n = 2 ** np.minimum(levels, 30)
    samples = float(np.sum((n + 1.0) * (n + 2.0) / 2))
    if samples > max_samples:
        raise ValueError(f"needle mesh {name} needs {samples:.3g} surface samples to voxelise at "
                         f"{pitch:.3g} mm (at most {max_samples:.3g}): its "
                         "triangles are too large for its wire; subdivide it")
    # The grid spans the triangles' bounds: at most about 400 x 400 x 6 cells, as the caller
    # bounds the extents (40 mm) and the pitch (at least 0.1 mm, a quarter of the thickness).
    origin = np.round(tri.min(axis=(0, 1)) / pitch).astype(np.int64)
    grid = np.zeros(np.round(tri.max(axis=(0, 1)) / pitch).astype(np.int64) - origin + 1, bool)
    for div in np.unique(n):
        faces = tri[n == div]
        for w in _barycentric(int(div)):
            chunk = max(1, _BLOCK // len(w))
            for k in range(0, len(faces), chunk):
                pts = np.einsum("pk,fkc->fpc", w, faces[k:k + chunk]).reshape(-1, 3)
                grid[tuple((np.round(pts / pitch).astype(np.int64) - origin).T)] = True
    filled = np.argwhere(ndimage.binary_fill_holes(grid))
    if len(filled) > max_voxels:
        raise ValueError(f"needle mesh {name} fills {len(filled)} voxels of {pitch:.3g} mm (at "
                         f"most {max_voxels}): a needle is a thin wire")
    return (filled + origin) * pitch


_BLOCK = 1_000_000  # samples handled at once


def _barycentric(div: int):
    """Barycentric weights (P, 3) of a triangle's grid of ``div`` divisions, in blocks."""
    rows = max(1, _BLOCK // (div + 1))
    for i0 in range(0, div + 1, rows):
        i = np.arange(i0, min(i0 + rows, div + 1))
        counts = div + 1 - i
        ii = np.repeat(i, counts)
        jj = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        yield np.stack([ii, jj, div - ii - jj], 1) / div


def skeleton(pts: np.ndarray, pitch: float) -> np.ndarray:
    """A centreline through voxel centres: mean position of each geodesic-distance level.

    Hop distances on the voxel adjacency graph (the 26 lattice neighbours) are measured from
    one end of the needle (the voxel farthest from an arbitrary one, the usual double sweep).
    Memory and time are linear in the number of voxels.
    """
    idx = np.rint((pts - pts.min(axis=0)) / pitch).astype(np.int64)
    shape = idx.max(axis=0) + 1
    label = np.full(shape, -1, dtype=np.int64)
    label[tuple(idx.T)] = np.arange(len(pts))
    offsets = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                        if (a, b, c) != (0, 0, 0)])

    def hops(start: int) -> np.ndarray:
        dist = np.full(len(pts), -1)
        dist[start], frontier, level = 0, np.array([start]), 0
        while frontier.size:
            level += 1
            nb = (idx[frontier][:, None] + offsets[None]).reshape(-1, 3)
            nb = nb[np.all((nb >= 0) & (nb < shape), axis=1)]
            nxt = np.unique(label[tuple(nb.T)])
            nxt = nxt[nxt >= 0]
            nxt = nxt[dist[nxt] < 0]
            dist[nxt] = level
            frontier = nxt
        return dist

    first = hops(0)
    h = hops(int(np.argmax(first)))
    h = np.where(h < 0, h.max() + 1, h)  # disconnected crumbs go to the end
    inverse = np.unique(h, return_inverse=True)[1]
    order = np.argsort(inverse, kind="stable")
    groups = np.split(pts[order], np.cumsum(np.bincount(inverse))[:-1])
    return np.array([g.mean(0) for g in groups])


def smooth(pts: np.ndarray, window: int = 5) -> np.ndarray:
    if len(pts) <= window:
        return pts
    kernel = np.ones(window) / window
    inner = np.stack([np.convolve(pts[:, k], kernel, mode="valid") for k in range(3)], 1)
    return np.concatenate([pts[:1], inner, pts[-1:]])


def resample(pts: np.ndarray, n: int) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    si = np.linspace(0, s[-1], n)
    return np.stack([np.interp(si, s, pts[:, k]) for k in range(3)], 1)
