"""The fidelity page's numbers and tables, from ``docs/data/fidelity.json``
(``python benchmarks/fidelity.py --json docs/data/fidelity.json``): nothing on the page is
typed; ``{{ fid.NAME }}`` values and two tables."""

from __future__ import annotations

import json
import math
import statistics
from functools import cache
from pathlib import Path

from .markdown import md_table

AXES = {0: "x", 1: "y", 2: "z"}


@cache
def load(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def _g(x: float, digits: int = 1) -> str:
    return f"{x:.{digits}f}"


def _looking(forward: list[float]) -> str:
    """The horizontal axis a camera looks along, as ``+x`` / ``−y``."""
    axis = max((0, 1), key=lambda i: abs(forward[i]))
    return ("+" if forward[axis] > 0 else "−") + AXES[axis]


def _resets(m: dict) -> dict:
    rows = m["resets"]["per_seed"]
    both = [r for r in rows if r["gripper_mean"] is not None and r["needle_mean"] is not None]
    mostly = [r for r in rows if r["px"] and 2 * r["at_255"] > r["px"]]
    out = {"px_median": f"{statistics.median(r['px'] for r in rows):g}",
           "px_min": str(min(r["px"] for r in rows)),
           "width_median": f"{statistics.median(r['width'] for r in rows):g}",
           "darker": str(sum(r["gripper_mean"] < r["needle_mean"] for r in both)),
           "compared": str(len(both)),
           "gripper_value": _g(statistics.median(r["gripper_mean"] for r in both), 0),
           "needle_value": _g(statistics.median(r["needle_mean"] for r in both), 0),
           "mostly_255": str(len(mostly)),
           "any_255": str(sum(r["at_255"] > 0 for r in rows))}
    if mostly:
        first = mostly[0]
        out.update(sat_seed=str(first["seed"]), sat_px=str(first["px"]),
                   sat_not_255=str(first["px"] - first["at_255"]))
    return out


def _version(m: dict) -> dict:
    cam, pose, ep = m["camera"], m["pose"], m["episodes"]
    out = {**_resets(m), "levels_per_mm": _g(m["levels_per_mm"], 2),
           "depth_near": f"{cam['depth_range_mm'][0]:g}", "depth_far": f"{cam['depth_range_mm'][1]:g}",
           "fov": f"{cam['fov_deg']:g}", "down": _g(pose["down_deg"]),
           "eye": ", ".join(f"{round(v, 1) + 0.0:+.1f}" for v in pose["eye_mm"]),
           "looking": _looking(pose["forward"]),
           "tip_in_view": f"{100 * m['in_view']['tip']:.1f} %",
           "hinge_in_view": f"{100 * m['in_view']['hinge']:.1f} %",
           "hinge_out": f"{100 * (1 - m['in_view']['hinge']):.0f} %",
           "gripper_near": _g(m["depth_extent"]["gripper_mm"][0]),
           "gripper_far": _g(m["depth_extent"]["gripper_mm"][1]),
           "needle_near": _g(m["depth_extent"]["needle_mm"][0]),
           "needle_far": _g(m["depth_extent"]["needle_mm"][1]),
           "steps": f"{ep['steps']:,}", "hidden": str(ep["hidden_steps"]),
           "success": str(ep["success"]), "in_order": str(ep["in_order"]),
           "align_low": _g(ep["align_height_mm"][0]), "align_high": _g(ep["align_height_mm"][1])}
    pattern, count = next(iter(ep["patterns"].items()))
    out.update(pattern=pattern.replace(" ", ", "), pattern_count=str(count))
    for axis, mo in m["motion"].items():
        out.update({f"{axis}_px": _g(mo["px_median"], 2), f"{axis}_px_min": _g(mo["px_min"], 2),
                    f"{axis}_levels": _g(mo["levels_median"])})
    return out


def values(path: Path) -> dict[str, str]:
    """Every ``fid.*`` value of the page, formatted."""
    d = load(path)
    out = {f"fid.{k}": f"{v:g}" for k, v in d["settings"].items()}
    out["fid.last_episode_seed"] = str(d["settings"]["episodes"] - 1)
    out["fid.last_reset_seed"] = str(d["settings"]["resets"] - 1)
    out["fid.wall_s"] = f"{d['wall_s']:.0f}"
    out["fid.start_height"] = "–".join(f"{h:g}" for h in d["start_height_mm"])
    for name, m in d["versions"].items():
        out.update({f"fid.{name}.{k}": v for k, v in _version(m).items()})
    a = d["authors"]
    out.update({f"fid.authors.{k}": f"{v:g}" for k, v in a["read"].items()
                if isinstance(v, (int, float))})
    out.update({"fid.authors.crop_fov": _g(a["crop"]["fov_deg"]),
                "fid.authors.crop_side": _g(a["crop"]["side_deg"]),
                "fid.authors.crop_down": _g(a["crop"]["down_deg"]),
                "fid.authors.levels_per_mm": _g(a["levels_per_mm"], 2),
                "fid.authors.vfov_deg": _g(math.degrees(a["read"]["vfov_rad"]), 2),
                "fid.authors.image": "{} × {}".format(*a["read"]["image_px"]),
                "fid.authors.tip_in_view": f"{100 * a['in_view']['tip']:.1f} %",
                "fid.authors.hinge_in_view": f"{100 * a['in_view']['hinge']:.1f} %",
                "fid.authors.hinge_out": f"{100 * (1 - a['in_view']['hinge']):.0f} %"})
    for axis, mo in a["motion"].items():
        out.update({f"fid.authors.{axis}_px": _g(mo["px_median"], 2),
                    f"fid.authors.{axis}_px_min": _g(mo["px_min"], 2)})
    for key, (repo, commit) in a["sources"].items():
        out[f"fid.source.{key}"] = f"`{repo}` at {commit}"
    v0, v1 = d["versions"]["v0"], d["versions"]["v1"]
    out["fid.px_ratio"] = _g(statistics.median(r["px"] for r in v1["resets"]["per_seed"])
                             / statistics.median(r["px"] for r in v0["resets"]["per_seed"]), 2)
    return out


def _box(mm) -> str:
    return " × ".join(f"{v:g}" for v in mm) + " mm"


def scene_table(path: Path) -> str:
    """The authors' scene beside v0's and v1's (what was read in their code; our specs)."""
    d = load(path)
    a, v = d["authors"]["read"], values(path)
    g0, g1 = d["versions"]["v0"]["gripper"], d["versions"]["v1"]["gripper"]
    rows = [
        ["gripper mask", "jaws and wrist (blue); the shaft red like the phantom (GNP "
         "`gym_np/asset/psm2_high_PID_rgb_phantom.yaml`, masks by colour: `gym_np/tool/segment.py`)",
         "shaft, wrist and jaws, one blue body",
         "jaws and wrist; the shaft a separate grey body, in no mask and not in the gripper label"],
        ["one jaw", f"{_box(a['jaw_mm'])} bounding box, the two closed {a['jaws_closed_mm']:g} mm "
         f"thick, the tip {a['jaw_tip_beyond_pivot_mm']:g} mm beyond the pivot (SRC "
         "`ADF/high_res/tool gripper1 link.STL`)", f"{_box(g0['jaw_mm'])}",
         f"drawn {_box(g1['jaw_mm'])} (opening direction, hinge axis, length); collision "
         "box v0's"],
        ["wrist", f"{_box(a['wrist_mm'])} (SRC `tool pitch link.STL`)", _box(g0["wrist_mm"]),
         f"drawn {_box(g1['wrist_mm'])}; collision box v0's"],
        ["shaft", f"Ø {a['shaft_diameter_mm']:g} mm (SRC `tool roll link.STL`)",
         f"Ø {2 * g0['shaft_radius_mm']:g} × {g0['shaft_length_mm']:g} mm, in the mask",
         f"Ø {2 * g1['shaft_radius_mm']:g} × {g1['shaft_length_mm']:g} mm, grey"],
        ["camera", f"{v['fid.authors.image']} px, vertical field of view "
         f"{a['vfov_rad']:g} rad = {v['fid.authors.vfov_deg']}° (GNP `world_stereo_modified.yaml`), "
         f"{a['camera_height_mm']:g} mm above the needle's plane, looking along −y, "
         f"{a['camera_pitch_deg']:g}° down, {a['camera_distance_mm']:g} mm from the needle spawn "
         f"box's centre (GNP `gym_np/param/default.yaml`); the pipeline keeps a "
         f"{a['crop_px']:g}-pixel square ({v['fid.authors.crop_fov']}°, GNP `suture_env.py`, "
         "`gym_np/tool/common.py`)",
         *[f"{d['versions'][n]['camera']['fov_deg']:g}° field of view, from "
           f"({v[f'fid.{n}.eye']}) mm, looking along {v[f'fid.{n}.looking']}, "
           f"{v[f'fid.{n}.down']}° down" for n in ("v0", "v1")]],
        ["depth code", f"a {a['depth_span_mm']:g} mm span, larger brighter "
         f"({v['fid.authors.levels_per_mm']} levels per mm; GNP `common.py` "
         "`convert_xyz_2_depth_image`)",
         *[f"distance along the optical axis {v[f'fid.{n}.depth_near']}–"
           f"{v[f'fid.{n}.depth_far']} mm, near = "
           f"{255 if d['versions'][n]['camera']['near_bright'] else 0}: "
           f"{v[f'fid.{n}.levels_per_mm']} levels per mm" for n in ("v0", "v1")]],
    ]
    return md_table(["", "the authors", "v0", "v1"], rows)


def measured_table(path: Path) -> str:
    """What the camera gives the agent, per version, and the authors' projected resets."""
    v = values(path)
    rows = []
    for n in ("v0", "v1"):
        rows.append([n, f"{v[f'fid.{n}.px_median']} ({v[f'fid.{n}.px_min']})",
                     v[f"fid.{n}.width_median"],
                     f"{v[f'fid.{n}.darker']} of {v[f'fid.{n}.compared']}",
                     f"{v[f'fid.{n}.mostly_255']} of {v['fid.resets']}",
                     *[f"{v[f'fid.{n}.{a}_px']} ({v[f'fid.{n}.{a}_px_min']})" for a in "xyz"],
                     ", ".join(v[f"fid.{n}.{a}_levels"] for a in "xyz"),
                     f"{v[f'fid.{n}.tip_in_view']}, {v[f'fid.{n}.hinge_in_view']}"])
    rows.append(["the authors (projected)", "—", "—", "—", "—",
                 *[f"{v[f'fid.authors.{a}_px']} ({v[f'fid.authors.{a}_px_min']})" for a in "xyz"],
                 "—", f"{v['fid.authors.tip_in_view']}, {v['fid.authors.hinge_in_view']}"])
    return md_table(["version", "gripper px (median, min)", "width (columns, median)",
                     "gripper darker than the needle", "gripper mostly at 255",
                     "px per x step (median, min)", "y step", "z step",
                     "depth levels per x, y, z step", "workspace in view (tip, hinge)"], rows)


def markers(path: Path) -> dict:
    return {"fidelity-scene": lambda: scene_table(path),
            "fidelity-measured": lambda: measured_table(path)}
