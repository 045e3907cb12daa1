import numpy as np
import pytest

from needlebench.tasks.needle_spec import make_needle
from needlebench.tasks.needles import (
    NAMED,
    RANDOM_RANGES,
    named_needle,
    sample_needle,
    tube_mesh,
)


def test_standard_footprint_and_wire():
    n = named_needle("standard")
    w, h = n.footprint
    assert abs(w - 16.0) < 0.3 and abs(h - 11.0) < 0.3
    assert n.wire_radius == pytest.approx(0.5)
    assert n.mesh_path and n.mesh_path.endswith(".obj")


@pytest.mark.parametrize("name, factor", [("small", 0.75), ("large", 1.3)])
def test_size_variants_are_scaled_copies(name, factor):
    std, var = named_needle("standard"), named_needle(name)
    np.testing.assert_allclose(var.centreline, std.centreline * factor, atol=1e-9)
    assert var.wire_radius == pytest.approx(std.wire_radius * factor)
    np.testing.assert_allclose(var.footprint, np.array(std.footprint) * factor, rtol=1e-9)
    np.testing.assert_allclose([pc.radius for pc in var.pieces], std.wire_radius * factor)


def _curvature(n):
    t = n.tangents[:, :2]
    ang = np.unwrap(np.arctan2(t[:, 1], t[:, 0]))
    return np.diff(ang) / np.diff(n.arc_length)


def test_irregular_needles_are_standard_sized_and_not_circular():
    std = named_needle("standard")
    k_std = _curvature(std)[2:-2]
    assert k_std.std() < 0.05 * abs(k_std.mean())  # a circle: constant curvature
    shapes = []
    for name in ("irregular1", "irregular2"):
        n = named_needle(name)
        assert max(n.footprint) == pytest.approx(max(std.footprint), abs=0.3)
        k = _curvature(n)[2:-2]
        assert k.std() > 0.5 * abs(k).mean()  # strongly varying curvature
        shapes.append(k)
    # The two irregular shapes differ from each other: J bends one way, S both ways.
    signs = [set(np.sign(k[np.abs(k) > 0.05]).astype(int)) for k in shapes]
    assert signs[0] != signs[1]


def test_collision_pieces_are_small_convex_and_cover_the_wire():
    for name in NAMED:
        n = named_needle(name)
        assert len(n.pieces) >= 10
        assert all(pc.kind == "capsule" and pc.length < 4.0 for pc in n.pieces)
        centres = np.array([pc.position for pc in n.pieces])
        gaps = np.linalg.norm(n.centreline[:, None] - centres[None], axis=2).min(1)
        assert gaps.max() < 2.0


def test_mesh_cache_is_reused():
    a, b = named_needle("standard"), named_needle("standard")
    assert a.mesh_path == b.mesh_path


def test_random_needles_vary_within_documented_ranges():
    rng = np.random.default_rng(0)
    needles = [sample_needle(rng) for _ in range(30)]
    lo, hi = RANDOM_RANGES["scale"]
    assert len({n.name for n in needles}) == 3
    for n in needles:
        assert 16 * lo * 0.7 < max(n.footprint) < 16 * hi + 2.0
        assert RANDOM_RANGES["wire_diameter_mm"][0] * lo / 2 <= n.wire_radius
        assert n.wire_radius <= RANDOM_RANGES["wire_diameter_mm"][1] * hi / 2
    again = [sample_needle(np.random.default_rng(0)) for _ in range(1)]
    np.testing.assert_array_equal(again[0].centreline, needles[0].centreline)


@pytest.mark.parametrize("name", ["standard", "irregular2"])
def test_user_mesh_skeleton_recovers_the_centreline(tmp_path, name):
    path = tmp_path / "needle.obj"
    ref = named_needle(name)
    tube_mesh(ref.centreline * 1.1, 0.6).export(path)
    n = make_needle(str(path))
    assert n.wire_radius == pytest.approx(0.6, abs=0.05)
    assert all(pc.kind == "capsule" for pc in n.pieces)
    truth = ref.centreline * 1.1
    gap = np.linalg.norm(n.centreline[:, None] - truth[None], axis=2).min(1)
    assert gap[1:-1].max() < 0.5 and gap.max() < 0.8  # within 0.5 mm of the wire, ends 0.8
    assert n.arc_length[-1] == pytest.approx(ref.arc_length[-1] * 1.1, rel=0.1)


@pytest.mark.parametrize(
    "scale, message", [(0.001, "millimetres"), (10.0, "millimetres")]
)
def test_user_mesh_in_wrong_units_is_rejected(tmp_path, scale, message):
    path = tmp_path / "needle.obj"
    tube_mesh(named_needle("standard").centreline * scale, 0.5 * scale).export(path)
    with pytest.raises(ValueError, match=message):
        make_needle(str(path))


def test_bad_needle_specs_name_the_value(tmp_path):
    with pytest.raises(ValueError, match="'bogus'"):
        make_needle("bogus")
    with pytest.raises(ValueError, match="does not exist"):
        make_needle(str(tmp_path / "missing.obj"))
    junk = tmp_path / "junk.obj"
    junk.write_text("this is not a mesh\n")
    with pytest.raises(ValueError, match="junk.obj"):
        make_needle(str(junk))
