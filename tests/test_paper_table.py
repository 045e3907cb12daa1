"""The paper's table (``leaderboard/paper.md``): the paper's figures beside the files' own."""

import copy
import json
import re
from pathlib import Path

from needlebench.leaderboard import paper_table, reported
from needlebench.leaderboard.submissions import load_submissions

BOARD = Path(__file__).resolve().parents[1] / "leaderboard"


def _rows(md: str) -> dict[str, list[str]]:
    rows = {}
    for line in md.splitlines():
        if line.startswith("| ") and not line.startswith("| the paper's result"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            rows[cells[0]] = cells[1:]
    return rows


def _finished_dreamerfd(records: list) -> list:
    """The board's finished DreamerfD paper-early runs of the table's task and preset."""
    return [r for r in records if r.data["protocol"] == "paper-early"
            and r.data["task"]["id"] == paper_table.TASK and r.data["agent"]["name"] == "dreamerfd"
            and r.data["agent"]["preset"] == paper_table.PRESET and "stopped_at" not in r.data]


def test_the_committed_page_is_the_generated_one():
    records, invalid = load_submissions(BOARD)
    assert not invalid
    assert (BOARD / "paper.md").read_text() == paper_table.markdown(records)


def test_needlebench_cells_come_from_the_files_and_the_paper_s_from_reported():
    records, _ = load_submissions(BOARD)
    rows = _rows(paper_table.markdown(records))
    files = [json.loads(p.read_text()) for p in (BOARD / "submissions").glob(
        f"dreamerfd--paper-early--{paper_table.TASK}--s*.json")]
    files = [d for d in files if d["agent"]["preset"] == paper_table.PRESET]
    assert files, "no DreamerfD paper-early file on v1"
    for step, paper in reported.curve_until(6000):
        paper_cell, mine, *_ = rows[f"DreamerfD, standard needle, {step // 1000}k steps "
                                    "(the authors' curve)"]
        assert paper_cell == f"{paper:.2f}"
        # every seed that reached the mark, a run stopped there (run --until) included
        rates = sorted(e["success_rate"] for d in files for e in d["evaluations"]
                       if e["step"] == step)
        assert f"{len(rates)} seed" in mine
        value = float(mine.split(" ")[0])
        if len(rates) == 2:  # the IQM of two seeds is their mean
            assert value == round(sum(rates) / 2, 2)
        assert rates[0] <= value <= rates[-1]
    transfer = [json.loads(p.read_text()) for p in (BOARD / "submissions").glob(
        f"dreamerfd--paper-transfer--{paper_table.TASK}--s*.json")]
    transfer = [d for d in transfer if d["agent"]["preset"] == paper_table.PRESET]
    for task, value in reported.TRANSFER.items():
        label = task.split("-")[1]
        paper_cell, mine, *_ = rows[f"DreamerfD, transfer to {label} (100 episodes)"]
        assert paper_cell == f"{value:.2f}"
        rates = sorted(e["success_rate"] for d in transfer for e in d["evaluations"]
                       if e["task"] == f"NeedlePick-{label}-v1")
        assert len(rates) == len(transfer)  # each file evaluated this needle on v1
        if len(rates) == 1:
            assert mine.startswith(f"{rates[0]:.2f} ") and "1 seed" in mine
        elif rates:
            assert rates[0] <= float(mine.split(" ")[0]) <= rates[-1]


def test_with_no_files_every_cell_says_so_and_no_level_is_claimed():
    rows = _rows(paper_table.markdown([]))
    assert len(rows) == len(reported.curve_until(paper_table.CURVE_AT)) + 1 + 5 + 3 + 5
    for _paper, mine, level, command in rows.values():
        assert mine == "no submission yet" and level in ("—", "not yet measured")
        assert re.search(r"needlebench (run|eval) ", command)


def test_a_curve_carried_on_counts_each_seed_once_and_shows_how_far_it_got():
    records, _ = load_submissions(BOARD)
    records = [r for r in records if r.data["protocol"] != "paper-train"]  # the board's own
    early = _finished_dreamerfd(records)
    assert early
    before = _rows(paper_table.markdown(records))
    carried_from = max(early, key=lambda r: r.seed)  # not seed 0: the commands' default
    data = copy.deepcopy(carried_from.data)  # carried on under paper-train, stopped at 8k of 140k
    data["protocol"], data["stopped_at"] = "paper-train", 8000
    data["evaluations"].append({**copy.deepcopy(data["evaluations"][-1]), "step": 8000})
    carried = type(carried_from)(file="carried.json", data=data)
    rows = _rows(paper_table.markdown([*records, carried]))
    for step, _ in reported.curve_until(6000):  # the early marks: the same seeds as before
        key = f"DreamerfD, standard needle, {step // 1000}k steps (the authors' curve)"
        assert rows[key][1] == before[key][1]
    eight = rows["DreamerfD, standard needle, 8k steps (the authors' curve)"]
    assert eight[1].startswith(f"{data['evaluations'][-1]['success_rate']:.2f}")
    assert "1 seed" in eight[1] and "--protocol paper-train" in eight[3]
    assert before["DreamerfD, standard needle, 8k steps (the authors' curve)"][1] == (
        "no submission yet")
    converged = next(v for k, v in rows.items() if k.startswith("DreamerfD, standard needle, "
                                                                 "converged"))
    assert converged[1] == "no submission yet"
    assert converged[2] == "not yet measured: the curve has reached 8k"
    ten = rows["DreamerfD, standard needle, 10k steps (the authors' curve)"]
    assert ten[1] == "no submission yet"
    for row in (ten, converged):  # marks not reached yet: the seed on its way to them
        assert f"for s in {data['seeds']['train']}; " in row[3]


def test_an_ablation_on_its_way_shows_its_last_mark_beside_dreamerfd_s_at_the_same_mark():
    records, _ = load_submissions(BOARD)
    records = [r for r in records if r.data["agent"]["name"] != "dreamerfd-no-bc"]
    early = _finished_dreamerfd(records)
    assert early
    data = copy.deepcopy(early[0].data)  # No BC, stopped at 4k of paper-early's 6k
    data["agent"]["name"], data["stopped_at"] = "dreamerfd-no-bc", 4000
    data["evaluations"] = [e for e in data["evaluations"] if e["step"] <= 4000]
    data["evaluations"][-1]["success_rate"] = 0.05
    stopped = type(early[0])(file="no-bc-at4000.json", data=data)
    key = "No BC (`dreamerfd-no-bc`), 6k steps"
    rows = _rows(paper_table.markdown([*records, stopped]))
    four = _rows(paper_table.markdown(records))[
        "DreamerfD, standard needle, 4k steps (the authors' curve)"][1].split(" ")[0]
    _paper, mine, level, command = rows[key]
    assert mine.startswith("0.05 ") and ", stopped at 4k of 6k; " in mine
    assert level == f"not yet measured: at 4k, 0.05 against DreamerfD's {four} at 4k"
    assert "--agent dreamerfd-no-bc " in command
    full = copy.deepcopy(early[0].data)  # once a run finishes, the stopped one gives way
    full["agent"]["name"] = "dreamerfd-no-bc"
    finished = type(early[0])(file="no-bc.json", data=full)
    mine, level = _rows(paper_table.markdown([*records, stopped, finished]))[key][1:3]
    assert "stopped at" not in mine and level.startswith(("met: ", "not met: "))
    assert mine.startswith(f"{full['evaluations'][-1]['success_rate']:.2f} ")
