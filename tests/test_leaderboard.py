"""The leaderboard: statistics against rliable, submission checks, pages, headless rendering."""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

from needlebench.agents.registry import AGENTS, resolve
from needlebench.leaderboard import browser, checks, figures, pages, stats, tables
from needlebench.leaderboard import submissions as subs
from needlebench.leaderboard.cells import eval_estimate
from needlebench.leaderboard.cli import add_subcommands
from needlebench.leaderboard.tables import md_escape
from needlebench.protocols import results
from needlebench.protocols.specs import PROTOCOLS

ENV = {"hardware": {}, "versions": {"python": "3.11", "needlebench": "0.1.0", "torch": None},
       "git": {"commit": None, "dirty": None}}
XSS = "<script>alert(1)</script>"


def _episode(seed: int, success: bool, h: bytes) -> dict:
    """A plausible episode: ``h[0] % 100 + 1`` steps for a success, ``h[1] % 8`` guarded."""
    length = 1 + h[0] % 100 if success else 100
    guarded = min(h[1] % 8, length - 1)
    ret = (1.0 if success else -0.1) - 0.001 * (length - 1 - guarded) - 0.01 * guarded
    return {"seed": seed, "success": success, "return": round(ret, 6), "length": length}


def first_party(agent: str, preset: str, overrides: dict | None) -> dict:
    """What a built-in ``agent``'s file records as the runner writes it: its config on
    ``preset`` (its first where it lacks that one) with ``overrides`` where they are valid,
    and needlebench's origin; {} for any other agent."""
    spec = AGENTS.get(agent)
    if spec is None:
        return {}
    if spec.presets and preset not in spec.presets:
        preset = "cpu" if "cpu" in spec.presets else spec.presets[0]
    try:
        run = resolve(agent, preset if spec.presets else None, overrides)
    except ValueError:  # overrides a test means to be refused
        run = resolve(agent, preset if spec.presets else None)
    return {"preset": preset, "config": run.config_dict(), "config_hash": run.config_hash,
            "origin": {"entry": spec.entry, "distribution": "needlebench", "version": "0.1.0",
                       "source_sha256": None, "commit": None}}


def outside(data: dict, dist: str = "sac", version: str = "1.2") -> dict:
    """``data`` as an outside agent's file: an origin of distribution ``dist``."""
    data["agent"]["origin"] = {"entry": f"{dist}.agent:Agent", "distribution": dist,
                               "version": version, "source_sha256": "ab" * 32}
    return data


def make_results(agent: str = "ppo", protocol: str = "quick-train", seed: int = 0,
                 level: float = 0.8, preset: str = "default",
                 task: str = "NeedlePick-Standard-v0", overrides: dict | None = None) -> dict:
    """A synthetic, valid results file; success grows to about ``level`` (per task offset).

    Episode lengths depend on the episode's seed, as a real agent's do on its needle; every
    episode is one the task can produce (a success's return for its length, failures time out).
    """
    spec = PROTOCOLS[protocol]
    seeds = spec.eval_seeds(seed)
    marks = ([(s, task) for s in spec.eval_steps()] if spec.trains
             else [(0, t) for t in spec.tasks_for(task)])
    evaluations = []
    for i, (step, t) in enumerate(marks):
        frac = (i + 1) / len(marks) if spec.trains else 1 - 0.1 * i
        k = min(len(seeds), round(level * frac * len(seeds)))
        episodes = [_episode(s, j < k, hashlib.sha256(f"{t}{s}".encode()).digest())
                    for j, s in enumerate(seeds)]
        evaluations.append(results.evaluation(step, t, episodes))
    agent_record = {"name": agent, "preset": preset, "config_hash": "0", "config": {},
                    **first_party(agent, preset, overrides)}
    if overrides is not None:
        agent_record["overrides"] = overrides
    data = results.build(protocol, task, agent_record, seed, seeds, evaluations, 1.0, ENV)
    data["created_utc"] = "2024-01-01T00:00:00Z"
    return data


def write(path: Path, data: dict) -> Path:
    path.write_text(json.dumps(data))
    return path


def snapshot(d: Path) -> dict[str, bytes]:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file()}


def fill(d: Path, tmp: Path, runs: list[dict]) -> None:
    for i, data in enumerate(runs):
        subs.submit(write(tmp / f"in{i}.json", data), d)


FULL = ([make_results("dreamerfd", seed=s, level=0.6 + 0.1 * s) for s in range(3)]
        + [make_results("ppo", seed=s, level=0.3 + 0.2 * s) for s in range(2)]
        + [make_results("scripted", level=1.0), make_results("dagger", level=0.9)]
        + [make_results("dreamerfd", "paper-transfer", seed=s, level=0.7 + 0.1 * s)
           for s in range(2)]
        + [make_results("ppo", "paper-transfer", level=0.5)]
        + [make_results("dreamerfd", "paper-robustness", level=0.8)]
        + [make_results("bc", "family-transfer", level=0.6)])


@pytest.fixture(scope="module")
def full(tmp_path_factory) -> Path:
    """A leaderboard built from every kind of submission."""
    d = tmp_path_factory.mktemp("full") / "leaderboard"
    fill(d, tmp_path_factory.mktemp("inputs"), FULL)
    pages.build(d)
    return d


# ---- statistics ----------------------------------------------------------------------------

@pytest.mark.parametrize("k, n, expect", [(8, 10, (0.4902, 0.9433)), (0, 20, (0.0, 0.1611)),
                                          (20, 20, (0.8389, 1.0)), (1, 2, (0.0945, 0.9055))])
def test_wilson_known_values(k, n, expect):
    assert stats.wilson(k, n) == pytest.approx(expect, abs=1e-4)


def test_wilson_rejects_impossible_counts():
    with pytest.raises(ValueError):
        stats.wilson(3, 2)


def test_iqm_matches_rliable():
    from rliable import metrics

    rng = np.random.default_rng(0)
    for shape in [(1, 1), (3, 1), (4, 2), (5, 3), (10, 5), (7,)]:
        x = rng.random(shape)
        assert stats.iqm(x) == metrics.aggregate_iqm(x)


@pytest.mark.parametrize("shape, statistic", [((5, 3), stats.iqm), ((4, 1), stats.iqm),
                                              ((6, 2), np.mean)])
def test_bootstrap_matches_rliable(shape, statistic):
    from rliable import library

    scores = np.random.default_rng(1).integers(0, 11, shape) / 10  # success rates, with ties
    np.random.seed(0)  # rliable's StratifiedBootstrap draws from numpy's global generator
    point, interval = library.get_interval_estimates(
        {"x": scores}, lambda s: np.array([statistic(s)]), reps=2000)
    assert statistic(scores) == point["x"][0]
    low, high = stats.bootstrap_ci(scores, statistic)
    assert (low, high) == pytest.approx(tuple(interval["x"][:, 0]), abs=0.04)
    assert low <= statistic(scores) <= high
    assert stats.bootstrap_ci(scores, statistic) == (low, high)  # fixed seed


def test_probability_of_improvement_matches_rliable():
    from rliable import metrics

    rng = np.random.default_rng(2)
    for nx, ny, tasks in [(3, 3, 1), (5, 2, 3), (1, 4, 2), (4, 4, 5)]:
        x, y = rng.integers(0, 5, (nx, tasks)) / 4, rng.integers(0, 5, (ny, tasks)) / 4
        assert stats.probability_of_improvement(x, y) == pytest.approx(
            metrics.probability_of_improvement(x, y), abs=1e-12)
    same = rng.random((3, 2))
    assert stats.probability_of_improvement(same, same) == 0.5


def test_ema_matches_paper_smoothing():
    assert figures.ema(np.array([0.0, 1.0, 1.0])) == pytest.approx([0.0, 0.3, 0.51])


# ---- submissions ---------------------------------------------------------------------------

def test_submit_copies_under_canonical_name(tmp_path):
    src = write(tmp_path / "run.json", make_results())
    target = subs.submit(src, tmp_path / "lb")
    sha = hashlib.sha256(src.read_bytes()).hexdigest()
    assert target.name == f"ppo--quick-train--NeedlePick-Standard-v0--s0--{sha[:10]}.json"
    assert target.read_bytes() == src.read_bytes()
    assert subs.validate(tmp_path / "lb") == []
    assert [r.file for r in subs.load_submissions(tmp_path / "lb")[0]] == [target.name]


def _nan(d):
    d["evaluations"][0]["mean_return"] = float("nan")


def _agg(d):
    d["evaluations"][0]["success_rate"] = 0.5 if d["evaluations"][0]["success_rate"] != 0.5 else 0


def _set(path: str, value):
    def edit(d):
        *keys, last = path.split(".")
        for k in keys:
            d = d[k]
        d[last] = value
    return edit


REJECTIONS = {
    "oversize": (lambda d: None, "larger than"),
    "invalid JSON": (None, "not valid JSON"),
    "NaN": (_nan, "NaN is not allowed"),
    "schema": (lambda d: d.pop("summary"), "schema"),
    "bad aggregates": (_agg, "success_rate"),
    "unknown protocol": (_set("protocol", "my-protocol"), "unknown protocol"),
    "unknown task": (_set("task.id", "NeedlePick-Mine-v0"), "unknown task"),
    "slash in name": (_set("agent.name", "../../etc/evil"), "does not match"),
    "backslash in preset": (_set("agent.preset", "a\\b"), "does not match"),
    "control character": (_set("agent.name", "bad\x1b[31mname"), "does not match"),
    "long name": (_set("agent.name", "x" * 65), "too long"),
    "contradicting supervision": (_set("agent.supervision", "privileged"), "contradicts"),
    "unknown supervision": (_set("agent.supervision", "teacher"), "agent/supervision"),
}


@pytest.mark.parametrize("kind", REJECTIONS)
def test_rejections_leave_submissions_unchanged(tmp_path, kind):
    d = tmp_path / "lb"
    subs.submit(write(tmp_path / "ok.json", make_results("scripted")), d)
    before = snapshot(d)
    edit, reason = REJECTIONS[kind]
    bad = tmp_path / "bad.json"
    if edit is None:
        bad.write_text('{"protocol": "quick-train", ')
    else:
        data = make_results()
        edit(data)
        bad.write_text(json.dumps(data))
        if kind == "oversize":
            bad.write_text(" " * checks.MAX_BYTES + bad.read_text())
    with pytest.raises(subs.Rejected) as err:
        subs.submit(bad, d)
    assert any(reason in p for p in err.value.problems), err.value.problems
    assert snapshot(d) == before


def test_duplicates_are_rejected(tmp_path):
    d = tmp_path / "lb"
    src = write(tmp_path / "a.json", make_results())
    subs.submit(src, d)
    before = snapshot(d)
    with pytest.raises(subs.Rejected, match="same content"):
        subs.submit(src, d)
    same_run = tmp_path / "b.json"
    same_run.write_text(json.dumps(make_results(), indent=2))  # other bytes, same run
    with pytest.raises(subs.Rejected, match="already"):
        subs.submit(same_run, d)
    assert snapshot(d) == before
    subs.submit(write(tmp_path / "c.json", make_results(seed=1)), d)  # another seed is welcome


def test_validate_lists_every_problem(tmp_path):
    d = tmp_path / "lb"
    target = subs.submit(write(tmp_path / "a.json", make_results()), d)
    sub = d / "submissions"
    (sub / "broken.json").write_text("{")
    data = make_results(seed=2)
    data["protocol"] = "nope"
    (sub / "nope.json").write_text(json.dumps(data))
    (sub / "notes.txt").write_text("hi")
    shutil.copy(target, sub / "renamed.json")
    lines = subs.validate(d)
    assert all(": " in line for line in lines) and len(lines) == 6
    assert any(line.startswith("broken.json: not valid JSON") for line in lines)
    assert any(line.startswith("nope.json: unknown protocol") for line in lines)
    assert any(line.startswith("notes.txt: ") for line in lines)
    assert any(line.startswith("renamed.json: named") for line in lines)
    assert any(line.startswith(f"renamed.json: the same run as {target.name}") for line in lines)
    assert any(line.startswith(f"renamed.json: the same episodes as {target.name}")
               for line in lines)
    with pytest.raises(ValueError, match="broken.json"):
        pages.build(d)


# ---- pages ---------------------------------------------------------------------------------

def test_strings_are_escaped(tmp_path):
    data = make_results(XSS)
    page = pages.render([subs.Record("x.json", data)])
    html, md = page["index.html"].decode(), page["README.md"].decode()
    assert XSS not in html and "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert XSS not in md and r"\<script\>alert(1)\</script\>" in md
    assert tables.md_escape("a|b`c*d_e[f]") == r"a\|b\`c\*d\_e\[f\]"
    # names are plain (see test_hostile_leaderboard); an override's free text goes through
    # submit and build
    d = tmp_path / "lb"
    img = "<img src=x onerror=alert(1)>|$x$_*`[p]`"
    free = outside(make_results("sac", overrides={"note": img}))  # its config is its own
    subs.submit(write(tmp_path / "a.json", free), d)
    pages.build(d)
    html, md = (d / "index.html").read_text(), (d / "README.md").read_text()
    assert "<img src=x" not in html and "&lt;img src=x onerror=alert(1)&gt;|$x$_*" in html
    assert r"\<img src=x onerror=alert(1)\>\|$x$\_\*\`\[p\]\`" in md


def _sections(md: str) -> dict[str, list[str]]:
    """Markdown table rows by section title: the header, the unverified rows (their table
    below the first: see test_unverified_rows_stand_apart), then the first table's rows."""
    out = {}
    for part in md.split("\n## ")[1:]:
        first, _, rest = part.partition("\n### ")
        rows, apart = ([line for line in text.splitlines() if line.startswith("| ")]
                       for text in (first, rest))
        out[part.splitlines()[0]] = rows[:1] + apart[1:] + rows[1:]
    return out


def test_tables_mark_seeds_paper_and_reference(full):
    md = (full / "README.md").read_text()
    html = (full / "index.html").read_text()
    train, transfer, family, robust = _sections(md).values()
    scripted, dreamer, ppo = (next(r for r in train if f" | {a} | " in r)
                              for a in ("scripted", "dreamerfd", "ppo"))
    assert "1 seed" in scripted and "Wilson" in scripted and "[" in scripted
    assert "3 seeds" in dreamer and "1 seed" not in dreamer and "reference" in dreamer
    assert "2 seeds" in ppo and "(2 vs 3 seeds)" in ppo
    ppo_transfer = next(r for r in transfer if r.startswith("| reward | ppo "))
    assert ppo_transfer.count("1 seed") == 6 and "(1 vs 2 seeds)" in ppo_transfer
    assert "reference" in robust[1] and robust[1].count("1 seed") == 4
    paper = "DreamerfD (paper, reported, not reproduced here)"
    assert all(any(paper in r for r in rows) for rows in (train, transfer, family, robust))
    assert "DreamerV2 (paper, reported, not reproduced here)" in md
    assert "0.84" in transfer[-1] and "0.78" in robust[-1] and "≈ 0 at 140k steps" in md
    assert "class=paper" in html
    for name in ("curves--quick-train--NeedlePick-Standard-v0.svg", "paper-transfer.svg",
                 "family-transfer.svg", "paper-robustness.svg"):
        assert (full / "figures" / name).is_file() and f"figures/{name}" in md
        assert f'src="figures/{name}"' in html
    assert "screenshot.png" not in md  # no committed picture to go stale


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip("|").split(" | ")]


def test_training_rows_show_the_100_episode_standard_column_and_v1_first(tmp_path):
    """A row's few-episode final beside its checkpoints' 100 paper-transfer episodes on the
    standard needle (matched by agent, config, task, seed and steps); v1 rows come first."""
    runs = []
    for s in (0, 1):
        for protocol, level in (("quick-train", 0.9), ("paper-transfer", 0.6)):
            data = make_results("dagger", protocol, seed=s, level=level)
            data["agent"]["trained_steps"] = 20_000
            runs.append(data)
    runs.append(make_results("dagger", seed=0, level=0.9, task="NeedlePick-Standard-v1"))
    stale = make_results("dagger", "paper-transfer", seed=0, level=0.1,
                         task="NeedlePick-Standard-v1")
    stale["agent"]["trained_steps"] = 2_000  # an earlier checkpoint: not the row's final
    runs.append(stale)
    d = tmp_path / "lb"
    fill(d, tmp_path, runs)
    pages.build(d)
    train = _sections((d / "README.md").read_text())["Training"]
    rows = [r for r in train if " | dagger | " in r]
    assert [("-v1 |" in r) for r in rows] == [True, False]
    header = _cells(train[0])
    column = header.index("final, standard needle, 100 episodes (transfer)")
    transfer = [r for r in subs.load_submissions(d)[0] if r.data["protocol"] == "paper-transfer"
                and r.data["task"]["id"].endswith("-v0")]
    expect = eval_estimate([r.data["evaluations"][0] for r in transfer]).text()
    assert _cells(rows[1])[column] == md_escape(expect) and "2 seeds" in expect
    assert _cells(rows[0])[column] == "—"


def test_every_table_has_a_supervision_column_and_groups_rows_by_it(full):
    md, html = (full / "README.md").read_text(), (full / "index.html").read_text()
    sections = list(_sections(md).values())
    assert len(sections) == 4 and all(_cells(rows[0])[:3] == ["supervision", "agent", "preset"]
                                      for rows in sections)
    assert html.count('<th title="click to sort">supervision</th>') == 8  # and 4 unverified
    train, _, family, _ = sections
    quick = [_cells(r)[:2] for r in train[1:] if "| quick-train |" in r and "paper" not in r]
    assert quick == [["reward", "ppo"], ["reward+demos", "dreamerfd"], ["expert", "dagger"],
                     ["privileged", "scripted"]]  # LABELS order, whatever the agents' names
    assert _cells(family[1])[:2] == ["demos", "bc"]  # an old file: supervision by the rule
    assert _cells(family[-1])[0] == "reward+demos" and "paper" in family[-1]
    assert "| Heldout-Straight |" in family[0] and len(_cells(family[0])) == 3 + 2 + 10 + 3
    assert all(_cells(rows[0])[-1] == "replay" for rows in sections)
    assert all(_cells(r)[-1] in ("unverified", "—") for rows in sections for r in rows[2:])
    assert '<td data-sort="4.0">expert</td>' in html  # the sort follows LABELS too


def test_recorded_supervision_is_shown_and_unknown_agents_sort_last(tmp_path):
    mine = make_results("sac", level=0.2)
    mine["agent"]["supervision"] = "reward"  # no rule for "sac": the recorded label stands
    records = [subs.Record(f"{i}.json", d) for i, d in enumerate(
        [mine, make_results("mystery", level=0.3), make_results("random", level=0.0)])]
    assert [r.group.supervision for r in records] == ["reward", "unknown", "none"]
    train = _sections(pages.render(records)["README.md"].decode())["Training"]
    runs = [_cells(r)[:2] for r in train[1:] if "paper" not in r]
    assert runs == [["none", "random"], ["reward", "sac"], ["unknown", "mystery"]]


def test_unverified_rows_stand_apart_and_outside_rows_show_their_digest():
    seen = {"matched": 3, "checkpoint": None}
    records = [subs.Record("a.json", make_results("ppo", level=0.5), verification=seen),
               subs.Record("b.json", make_results("random", level=0.0)),
               subs.Record("c.json", outside(make_results("sac", level=0.4)), verification=seen)]
    md = pages.render(records)["README.md"].decode()
    first, _, apart = md.partition("### Training: unverified rows")
    first = first.partition("## Training")[2]
    assert " | ppo | " in first and " | random | " not in first and "paper" in first
    assert " | random | " in apart.partition("\n## ")[0]
    assert "| sac (sac 1.2, source abababababab) |".replace("abababababab", "ab" * 5) in first
    assert "replay-verified 3/3" in first and "unverified" not in first.replace(
        "Training: unverified", "")


def test_missing_figures_are_said(tmp_path):
    d = tmp_path / "lb"
    subs.submit(write(tmp_path / "a.json", make_results()), d)
    pages.build(d)
    md = (d / "README.md").read_text()
    assert "No paper-transfer submissions yet" in md and "No paper-robustness" in md
    assert "No family-transfer submissions yet" in md
    assert "| reward | ppo | default | quick-train |" in md and "| — | — |" in md  # no dreamerfd
    # paper-early and paper-train have no submission: their figures show the authors' curve.
    assert sorted(p.name for p in (d / "figures").iterdir()) == [
        "curves--paper-early--NeedlePick-Standard-v0.svg",
        "curves--paper-train--NeedlePick-Standard-v0.svg",
        "curves--quick-train--NeedlePick-Standard-v0.svg"]


def test_the_authors_curve_is_drawn_and_tabled_as_reported(tmp_path):
    from needlebench.leaderboard import reported

    d = tmp_path / "lb"
    subs.submit(write(tmp_path / "a.json", make_results()), d)
    pages.build(d)
    assert [s for s, _ in reported.CURVE] == list(range(2000, 140_001, 2000))
    assert reported.curve_until(20_000)[-1] == (20_000, 0.25)
    train = _sections((d / "README.md").read_text())["Training"]
    row = next(r for r in train if "the authors' curve at 20k" in r)
    assert "(paper, reported, not reproduced here)" in row and "| quick-train |" in row
    assert "0.25 (reported, 20k steps)" in row and "0.30 (at 10k)" in row and "50k" in row
    label = "<!-- DreamerfD, the authors' curve, 1 seed (paper, reported, not reproduced here) -->"
    for protocol in ("quick-train", "paper-train"):
        svg = (d / "figures" / f"curves--{protocol}--NeedlePick-Standard-v0.svg").read_text()
        assert label in svg


def test_build_is_deterministic(full, tmp_path):
    other = tmp_path / "lb"
    shutil.copytree(full / "submissions", other / "submissions")
    pages.build(other)
    first = snapshot(other)
    assert first == snapshot(full)
    pages.build(other)
    assert snapshot(other) == first
    svg = (other / "figures" / "paper-transfer.svg").read_text()
    assert "<dc:date>" not in svg


def test_check_detects_stale_pages(full, tmp_path):
    d = tmp_path / "lb"
    shutil.copytree(full, d)
    assert pages.build(d, check=True)
    subs.submit(write(tmp_path / "new.json", make_results("ppo", seed=5)), d)
    with pytest.raises(pages.Stale) as err:
        pages.build(d, check=True)
    assert "README.md" in err.value.files and "index.html" in err.value.files
    before = snapshot(d)
    with pytest.raises(pages.Stale):
        pages.build(d, check=True)
    assert snapshot(d) == before  # check writes nothing
    pages.build(d)
    pages.build(d, check=True)
    (d / "README.md").write_text((d / "README.md").read_text() + "edit\n")
    (d / "figures" / "old.svg").write_text("<svg/>")
    with pytest.raises(pages.Stale) as err:
        pages.build(d, check=True)
    assert err.value.files == ["README.md", "figures/old.svg (no longer generated)"]
    pages.build(d)
    assert not (d / "figures" / "old.svg").exists()
    pages.build(d, check=True)


def test_cli(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    add_subcommands(parser.add_subparsers(required=True))

    def run(*argv: str) -> int:
        args = parser.parse_args(["leaderboard", *argv])
        return args.func(args)

    d = str(tmp_path / "lb")
    src = write(tmp_path / "a.json", make_results())
    assert run("submit", str(src), "--dir", d) == 0
    assert run("submit", str(src), "--dir", d) == 1
    assert "rejected: the same content" in capsys.readouterr().err
    assert run("build", "--check", "--dir", d) == 1
    assert "stale: README.md" in capsys.readouterr().err
    assert run("build", "--dir", d) == 0 and run("build", "--check", "--dir", d) == 0
    assert run("validate", "--dir", d) == 0
    (tmp_path / "lb" / "submissions" / "x.json").write_text("[]")
    assert run("validate", "--dir", d) == 1
    assert "x.json: a results file is a JSON object" in capsys.readouterr().out
    assert run("build", "--dir", d) == 1


# ---- headless browser ----------------------------------------------------------------------

def test_browser_renders_tables_and_figures(full, tmp_path):
    if browser.chromium() is None:
        pytest.skip("chromium is not installed")
    dom = browser.dump_dom(full / "index.html")
    # Each section (training, paper-transfer, family-transfer, paper-robustness): a table of
    # head and the paper's rows (no run of FULL is verified), then its unverified rows' own
    # table, head and runs.
    assert dom.count("<tr") == (1 + 4 + 1 + 4) + (1 + 1 + 1 + 2) + (1 + 1 + 1 + 1) + (1 + 1 + 1 + 1)
    assert dom.count("<img") == 6 and "dreamerfd" in dom
    png = browser.screenshot(full / "index.html", tmp_path / "shot.png")
    head = png.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", head[16:24]) == (1200, 1600)
    assert png.stat().st_size > 20_000
