"""Hostile submissions: each test here failed on the leaderboard before its rule existed."""

from __future__ import annotations

import copy
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
from test_leaderboard import make_results, outside, snapshot, write

from needlebench.leaderboard import figures, pages, reported, tables
from needlebench.leaderboard import submissions as subs
from needlebench.protocols import results
from needlebench.protocols.specs import PROTOCOLS

REPO = Path(__file__).resolve().parents[1]


def reseed(data: dict, seed: int) -> dict:
    """The same episodes presented as a run of training seed ``seed``."""
    data = copy.deepcopy(data)
    seeds = PROTOCOLS[data["protocol"]].eval_seeds(seed)
    data["seeds"] = {"train": seed, "eval": seeds}
    for ev in data["evaluations"]:
        for episode, s in zip(ev["episodes"], seeds):
            episode["seed"] = s
    return data


def rejected(tmp_path: Path, data: dict | str, d: Path | None = None) -> list[str]:
    """The problems for which ``submit`` refuses ``data``; the submissions stay as they were."""
    d = d or tmp_path / "lb"
    before = snapshot(d) if d.exists() else {}
    src = tmp_path / "hostile.json"
    src.write_text(data if isinstance(data, str) else json.dumps(data))
    with pytest.raises(subs.Rejected) as err:
        subs.submit(src, d)
    assert (snapshot(d) if d.exists() else {}) == before
    return err.value.problems


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "needlebench.cli", *args], capture_output=True,
                          text=True, cwd=REPO, check=False)


def test_committed_submissions_still_validate():
    assert subs.validate(REPO / "leaderboard") == []


# ---- 1. evaluation seeds belong to the protocol; no run twice ------------------------------

@pytest.mark.parametrize("seeds", ["train 7", "0..9", "2**64+k"])
def test_eval_seeds_are_the_protocols(seeds):
    data = make_results()
    if seeds == "train 7":
        data["seeds"]["train"] = 7
    else:
        new = list(range(10)) if seeds == "0..9" else [2**64 + k for k in range(10)]
        data["seeds"]["eval"] = new
        for ev in data["evaluations"]:
            for episode, s in zip(ev["episodes"], new):
                episode["seed"] = s
    found = results.problems(data)
    assert found and any("seed" in line for line in found), found


def test_reposted_episodes_are_refused(tmp_path):
    d = tmp_path / "lb"
    original = make_results()
    subs.submit(write(tmp_path / "a.json", original), d)
    as_seed_7 = reseed(original, 7)
    assert results.problems(as_seed_7) == []  # a valid file on its own
    renamed = copy.deepcopy(original)
    renamed["agent"]["name"] = "ppo2"
    shuffled = reseed(original, 3)
    for ev in shuffled["evaluations"]:
        ev["episodes"].reverse()  # another order in the file, the same episodes per seed
    for repost in (as_seed_7, renamed, shuffled):
        assert any("the same episodes as" in p for p in rejected(tmp_path, repost, d))
    # and a repost dropped straight into the folder
    raw = json.dumps(as_seed_7).encode()
    name = subs.canonical_name(as_seed_7, hashlib.sha256(raw).hexdigest())
    (d / "submissions" / name).write_bytes(raw)
    assert any(name in line and "the same episodes" in line for line in subs.validate(d))


def test_episode_independent_outcomes_may_repeat(tmp_path):
    """A policy whose every episode times out alike says nothing about its seed: not a repost;
    a scripted agent succeeds everywhere, but its lengths differ with the needles."""
    d = tmp_path / "lb"
    for seed in range(2):
        data = outside(make_results("stuck", seed=seed, level=0.0), "stuck")
        for ev in data["evaluations"]:
            for episode in ev["episodes"]:
                episode.update(success=False, length=100)
                episode["return"] = -0.199
            ev["mean_return"] = -0.199
        subs.submit(write(tmp_path / f"stuck{seed}.json", data), d)
    for seed in range(3):
        subs.submit(write(tmp_path / f"s{seed}.json", make_results("scripted", seed=seed,
                                                                   level=1.0)), d)
    assert subs.validate(d) == []
    pages.build(d)
    rows = (d / "README.md").read_text().splitlines()
    assert any(r.startswith("| unknown (declared) | stuck (stuck 1.2, source abababab") and
               "2 seeds" in r for r in rows)
    assert any(r.startswith("| privileged | scripted | default |") and "3 seeds" in r
               for r in rows)


# ---- 2. every integer bounded --------------------------------------------------------------

@pytest.mark.parametrize("field, value", [("seeds.train", 10**300), ("seeds.train", -1),
                                          ("agent.trained_steps", 10**30),
                                          ("summary.total_successes", 10**40),
                                          ("seeds.train", 7.0)],
                         ids=["300 digits", "negative", "trained steps", "successes", "7.0"])
def test_integers_are_bounded(tmp_path, field, value):
    data = reseed(make_results(), 7)
    *keys, last = field.split(".")
    target = data
    for k in keys:
        target = target[k]
    target[last] = value
    found = rejected(tmp_path, data)
    assert any(last in p and ("maximum" in p or "minimum" in p or "integer" in p)
               for p in found), found


# ---- 3. deep nesting -----------------------------------------------------------------------

def _deep(levels: int) -> str:
    good = json.dumps(outside(make_results("sac")))
    return good.replace('"config": {}', '"config": ' + '{"a": ' * levels + "1" + "}" * levels)


@pytest.mark.parametrize("levels", [900, 100_000])
def test_deep_nesting_is_one_problem(tmp_path, levels):
    found = rejected(tmp_path, _deep(levels))
    assert len(found) == 1 and "nested" in found[0], found
    bad = tmp_path / "deep.json"
    bad.write_text(_deep(levels))
    proc = _cli("validate", str(bad))
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr[-500:]
    assert "nested" in proc.stdout and len(proc.stdout.splitlines()) == 1
    d = tmp_path / "lb"
    (d / "submissions").mkdir(parents=True)
    (d / "submissions" / "deep.json").write_text(_deep(levels))
    lines = subs.validate(d)
    assert len(lines) == 1 and lines[0].startswith("deep.json: ") and "nested" in lines[0]


def test_problem_lines_quote_hostile_keys():
    data = json.loads(json.dumps(make_results()))
    data["agent"]["config"] = {"\x1b[2J\u202e": float("nan")}
    found = results.problems(data)
    assert found == ['agent.config."\\u001b[2J\\u202e" is nan'], found


# ---- 4. plain names only, entities escaped -------------------------------------------------

@pytest.mark.parametrize("field, value", [
    ("name", "&#x202E;dfremaerd"), ("name", "dreamerfd "), ("name", "dr\u0435amerfd"),
    ("name", "dreamer fd"), ("preset", "small\u200b"), ("preset", "&lt;")])
def test_names_outside_the_allow_list_are_refused(tmp_path, field, value):
    data = make_results()
    data["agent"][field] = value
    found = rejected(tmp_path, data)
    assert any(f"agent/{field}" in p and "does not match" in p for p in found), found


def test_markdown_escapes_entities():
    assert tables.md_escape("&#x202E;x") == "&amp;#x202E;x"
    assert tables.md_escape("a&b") == "a&amp;b"


# ---- 5. reserved marker, dates, duplicate keys ---------------------------------------------

@pytest.mark.parametrize("field, value", [
    ("name", f"DreamerfD {reported.MARKER}"), ("name", "DreamerfD-Reported"),
    ("preset", "not-reproduced-here"), ("overrides", {"note": "reported here"})])
def test_the_reported_marker_is_reserved(tmp_path, field, value):
    data = make_results()
    data["agent"][field] = value
    assert rejected(tmp_path, data)


def test_reported_rows_come_from_the_paper_only(tmp_path):
    d = tmp_path / "lb"
    subs.submit(write(tmp_path / "a.json", make_results("dreamerfd")), d)
    pages.build(d)
    md = (d / "README.md").read_text()
    marked = [line for line in md.splitlines() if reported.MARKER in line]
    # four training rows (two of the authors' curve), paper- and family-transfer, robustness
    assert len(marked) == 7
    assert (d / "index.html").read_text().count("<tr class=paper>") == 7


@pytest.mark.parametrize("created", ["yesterday", "2024-02-30T00:00:00Z", "1970-01-01T00:00:00Z",
                                     "9999-01-01T00:00:00Z", "2024-01-01T00:00:00+05:00",
                                     "2024-01-01 00:00:00Z"])
def test_created_utc_is_a_sane_utc_time(tmp_path, created):
    data = make_results()
    data["created_utc"] = created
    found = rejected(tmp_path, data)
    assert any("created_utc" in p for p in found), found


def test_created_utc_accepts_what_the_runner_writes():
    data = make_results()
    for created in ("2026-12-13T15:42:17Z", "2024-01-01T00:00:00.25Z"):
        data["created_utc"] = created
        assert results.problems(data) == []


def test_duplicate_keys_are_refused(tmp_path):
    text = json.dumps(make_results())
    twice = text.replace('"protocol": "quick-train"',
                         '"protocol": "paper-train", "protocol": "quick-train"', 1)
    assert twice != text
    found = rejected(tmp_path, twice)
    assert found == ["not valid JSON: duplicate key protocol"], found
    (tmp_path / "twice.json").write_text(twice)
    with pytest.raises(ValueError, match="duplicate key protocol"):
        results.load(tmp_path / "twice.json")


# ---- 6. --dir that is no writable folder ---------------------------------------------------

@pytest.mark.parametrize("where", ["a file", "submissions a file", "unwritable"])
def test_submit_to_a_bad_dir_is_one_line(tmp_path, where):
    src = write(tmp_path / "run.json", make_results())
    target = {"a file": tmp_path / "file", "submissions a file": tmp_path / "lb",
              "unwritable": Path("/proc")}[where]
    if where == "a file":
        target.write_text("x")
    elif where == "submissions a file":
        target.mkdir()
        (target / "submissions").write_text("x")
    proc = _cli("leaderboard", "submit", str(src), "--dir", str(target))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and str(target) in proc.stderr, proc.stderr


# ---- overrides -----------------------------------------------------------------------------

def test_overrides_are_their_own_row(tmp_path):
    d = tmp_path / "lb"
    subs.submit(write(tmp_path / "a.json", make_results("dreamerfd", preset="small")), d)
    with pytest.raises(subs.Rejected, match="already"):  # {} is no override: the same run
        subs.submit(write(tmp_path / "b.json", make_results("dreamerfd", preset="small",
                                                            overrides={})), d)
    for seed in range(2):
        subs.submit(write(tmp_path / f"o{seed}.json", make_results(
            "dreamerfd", seed=seed, level=0.5, preset="small",
            overrides={"batch": 16, "lr_model": 0.0002, "obs": "mixed", "horizon": 10})), d)
    assert subs.validate(d) == []
    pages.build(d)
    rows = (d / "README.md").read_text().splitlines()
    plain = next(r for r in rows if r.startswith("| reward+demos | dreamerfd | small | quick"))
    changed = next(r for r in rows if r.startswith(
        "| reward+demos | dreamerfd | small; batch=16; horizon=10; lr\\_model=0.0002; obs=mixed | "
        "quick"))
    assert "reference" in plain and "1 seed" in plain  # the reference has no overrides
    assert "2 seeds" in changed and "(2 vs 1 seeds)" in changed
    group = subs.load_submissions(d)[0][-1].group  # the legend (SVG text is paths)
    assert figures._label(group, 2) == ("dreamerfd (small; batch=16; horizon=10; "
                                        "lr_model=0.0002; obs=mixed) [reward+demos], 2 seeds")


@pytest.mark.parametrize("overrides", [{"bad key": 1}, {"k": [1]}, {"k": {"a": 1}},
                                       {"k": "x\u202ey"}, {"k": 10**30}, {"": 1},
                                       {"k": "x" * 65}])
def test_bad_overrides_are_refused(tmp_path, overrides):
    found = rejected(tmp_path, make_results(overrides=overrides))
    assert any("overrides" in p for p in found), found


def test_validate_takes_dir(tmp_path):
    d = tmp_path / "lb"
    subs.submit(write(tmp_path / "a.json", make_results()), d)
    proc = _cli("leaderboard", "validate", "--dir", str(d))
    assert proc.returncode == 0 and proc.stdout.strip() == f"{d}: ok", proc.stderr


# ---- origins: checked against the agents, not read -----------------------------------------

def _relabelled_dagger() -> dict:
    """An outside row relabelled as a built-in: no origin, a preset dagger does not have."""
    data = outside(make_results("sac", level=0.7))
    data["agent"].update(name="dagger", supervision="expert", preset="turbo")
    del data["agent"]["origin"]
    return data


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["agent"].pop("origin"), ["records no origin"]),
    (lambda d: d["agent"]["origin"].update(distribution="ceo-linear"), ["built-in agent",
                                                                         "ceo-linear"]),
    (lambda d: d["agent"].update(preset="turbo"), ["no preset 'turbo'"]),
    (lambda d: d["agent"]["config"].update(batch_size=3), ["batch_size=3"]),
])
def test_a_built_in_agent_s_file_must_carry_its_origin_preset_and_config(tmp_path, edit, words):
    data = make_results("ppo")
    edit(data)
    found = rejected(tmp_path, data)
    assert any(all(w in p for w in words) for p in found), found


def test_a_file_relabelled_as_a_built_in_or_without_an_origin_is_refused(tmp_path):
    found = rejected(tmp_path, _relabelled_dagger())
    assert any("records no origin" in p for p in found) and any("turbo" in p for p in found)
    bare = outside(make_results("ceo-linear"))
    del bare["agent"]["origin"]
    assert any("no built-in agent" in p for p in rejected(tmp_path, bare))
    # dropped straight into the folder: the build refuses it too
    d = tmp_path / "lb"
    subs.submit(write(tmp_path / "ok.json", make_results()), d)
    raw = json.dumps(bare).encode()
    (d / "submissions" / subs.canonical_name(bare, hashlib.sha256(raw).hexdigest())).write_bytes(raw)
    assert any("no built-in agent" in line for line in subs.validate(d))


def test_submit_without_dir_needs_the_checkout_s_leaderboard(tmp_path):
    src = write(tmp_path / "run.json", make_results())
    proc = subprocess.run([sys.executable, "-m", "needlebench.cli", "leaderboard", "submit",
                           str(src)], capture_output=True, text=True, cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "--dir" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "leaderboard").exists()
