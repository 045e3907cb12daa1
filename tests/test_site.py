"""The site's generators (``docs/sitegen``): task cards carry the ``state`` table and their
arguments; the fidelity and speed pages' numbers are their JSON files', none typed."""

from __future__ import annotations

import copy
import json
import re
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
sys.path.insert(0, str(DOCS))

from sitegen import fidelity, speed, values  # noqa: E402
from sitegen.markdown import fill, rst  # noqa: E402
from sitegen.tasks import DEFAULTS, FAMILIES, state_table, task_page  # noqa: E402

from needlebench.tasks.actions import STATE_FIELDS  # noqa: E402

FIDELITY_JSON = DOCS / "data" / "fidelity.json"
USER_PAGES = ["index.md", "tasks/index.md", "observations.md", "protocols.md", "submit.md",
              "sweeps.md", "agents/index.md", "your-agent.md", "speed.md", "fidelity.md"]


def _fidelity_page(path: Path = FIDELITY_JSON) -> str:
    """The page as built, its whitespace runs made single spaces."""
    return " ".join(fill((DOCS / "fidelity.md").read_text(), fidelity.markers(path), {
        **values.values(), **fidelity.values(path)}).split())


@pytest.mark.parametrize("needle", ["standard", "random", "heldout-hook"])
def test_task_page_is_a_task_card(needle):
    page = task_page(needle, FAMILIES[needle])
    assert state_table() in page
    rows = [line for line in state_table().splitlines()[2:]]
    assert len(rows) == len(STATE_FIELDS) and all(f"`{f}`" in page for f in STATE_FIELDS)
    for section in ("## Description", "## Randomisation", "## Success", "## Action space",
                    "## Observation spaces", "## Task ids and their arguments"):
        assert section in page
    assert all(f"| `{name}` |" in page for name in DEFAULTS)  # every gym.make argument
    assert all(f"`{t}`" in page for t in FAMILIES[needle])
    assert f"../images/tasks/{needle}.gif" in page and (DOCS / f"images/tasks/{needle}.gif").is_file()


def test_literals_broken_over_lines_stay_code():
    assert rst("``needle_pose=(x, y,\n    yaw)``") == "`needle_pose=(x, y, yaw)`"


def test_fidelity_page_numbers_are_the_json():
    page, d = _fidelity_page(), json.loads(FIDELITY_JSON.read_text())
    assert "{{" not in page and "<!-- gen:" not in page
    v1 = d["versions"]["v1"]
    px = sorted(r["px"] for r in v1["resets"]["per_seed"])
    median = (px[len(px) // 2 - 1] + px[len(px) // 2]) / 2 if len(px) % 2 == 0 else px[len(px) // 2]
    assert f"covers {median:g} pixels" in page
    far = v1["depth_extent"]["gripper_mm"][1]
    assert f"{far:.1f}" in page
    assert f"{v1['episodes']['hidden_steps']} of the {v1['episodes']['steps']:,} steps" in page


def test_fidelity_page_follows_its_json(tmp_path):
    d = json.loads(FIDELITY_JSON.read_text())
    changed = copy.deepcopy(d)
    changed["versions"]["v1"]["depth_extent"]["gripper_mm"][1] = 123.4
    changed["versions"]["v1"]["episodes"]["hidden_steps"] = 7
    path = tmp_path / "fidelity.json"
    path.write_text(json.dumps(changed))
    page = _fidelity_page(path)
    assert "123.4 mm away" not in _fidelity_page() and "123.4" in page
    assert f"7 of the {d['versions']['v1']['episodes']['steps']:,} steps" in page


def test_fidelity_page_claims_hold_in_its_json():
    """The page's words (nearer and farther than the range, x across the view, ...) are true
    of the measurements it prints."""
    d = json.loads(FIDELITY_JSON.read_text())
    v0, v1 = d["versions"]["v0"], d["versions"]["v1"]
    near, far = v1["camera"]["depth_range_mm"]
    assert v1["depth_extent"]["gripper_mm"][0] < near and v1["depth_extent"]["gripper_mm"][1] > far
    assert near <= v1["depth_extent"]["needle_mm"][0] and v1["depth_extent"]["needle_mm"][1] <= far
    assert v1["motion"]["x"]["px_median"] > v0["motion"]["x"]["px_median"]
    assert v1["motion"]["y"]["px_median"] < v0["motion"]["y"]["px_median"]
    assert v1["motion"]["z"]["levels_median"] < v1["motion"]["y"]["levels_median"]
    rows = v1["resets"]["per_seed"]
    assert 0 < sum(r["gripper_mean"] < r["needle_mean"] for r in rows) < len(rows) / 2
    assert any(2 * r["at_255"] > r["px"] for r in rows)
    assert v1["episodes"]["in_order"] == v1["episodes"]["episodes"]
    assert abs(d["authors"]["crop"]["down_deg"] - v1["pose"]["down_deg"]) < 0.1


def test_hand_written_pages_type_no_measurement():
    """Outside ``{{ values }}``, generated markers, code and links, a user page states no
    decimal number, percentage or tally; every value it names exists."""
    known = {**values.values(), **fidelity.values(FIDELITY_JSON)}
    for name in USER_PAGES:
        text = (DOCS / name).read_text()
        assert set(re.findall(r"\{\{ *([\w.-]+) *\}\}", text)) <= set(known), name
        prose = re.sub(r"```.*?```|`[^`]*`|\{\{.*?\}\}|<!--.*?-->|\]\([^)]*\)", "", text,
                       flags=re.S)
        typed = re.findall(r"\d+\.\d+|\d+ ?%|\d+ of \d+|\d+ × \d+", prose)
        assert not typed, (name, typed)


def test_speed_tables_are_the_json():
    folder = DOCS / "data" / "speed"
    tables = {k: f() for k, f in speed.markers(folder).items()}
    env = json.loads((folder / "env_speed.json").read_text())
    row = env["results"]["rows"][0]
    assert f"| {row['case']} | {row['steps']} | {row['steps_per_s']:.0f} |" in tables["speed-env"]
    assert env["command"] in tables["speed-env"] and env["machine"]["cpu"] in tables["speed-env"]
    demo = json.loads((folder / "demo_success.json").read_text())["results"]["rows"][0]
    assert f"{demo['successes']} / {demo['episodes']}" in tables["speed-demo"]
    dreamer = json.loads((folder / "dreamer_speed.json").read_text())["results"]["rows"][0]
    assert f"{dreamer['updates_per_s']:.2f}" in tables["speed-dreamer"]
