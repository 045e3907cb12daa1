"""The leaderboard's tables, as data and as Markdown and HTML (every cell escaped)."""

from __future__ import annotations

import html
import json
import re
from dataclasses import dataclass

from ..protocols.specs import PROTOCOLS, TRANSFER_TASKS
from ..protocols.supervision import LABELS
from . import reported
from .cells import (
    REFERENCE,
    UNVERIFIED,
    Cell,
    estimate,
    eval_estimate,
    evaluation_of,
    final,
    groups,
    improvement,
    mean_over_marks,
    reference,
    replay_cell,
    steps_to_half,
    task_matrix,
    transfer_standard,
)
from .submissions import Record, RowKey


def task_label(task: str) -> str:
    """A column label: ``NeedlePick-Heldout-Straight-v0`` is ``Heldout-Straight``."""
    return task.removeprefix("NeedlePick-").rsplit("-", 1)[0]


NAME_HEADERS = ["supervision", "agent", "preset"]
CURVE_PROTOCOLS = ("paper-early", "quick-train")  # rows of the authors' curve up to their end
REPLAY_HEADER = "replay"  # cells.replay_cell: episodes replayed from the checkpoints


@dataclass(frozen=True)
class Table:
    title: str
    headers: list[str]
    rows: list[tuple[list[Cell], bool]]  # (cells, is a paper-reported row: reported.py only)


def _supervision_cell(label: str) -> Cell:
    """Sorted in :data:`LABELS` order, as the rows are."""
    return Cell(label, LABELS.index(label) if label in LABELS else len(LABELS))


def _name_cells(key: RowKey) -> list[Cell]:
    """An outside agent's row names its distribution; its supervision is as it declares."""
    if key.origin:
        label = _supervision_cell(key.supervision)
        return [Cell(f"{label.text} (declared)", label.sort), Cell(f"{key.agent} ({key.origin})"),
                Cell(key.variant)]
    return [_supervision_cell(key.supervision), Cell(key.agent), Cell(key.variant)]


def _paper_cells(label: str) -> list[Cell]:
    return [_supervision_cell(reported.SUPERVISION), Cell(f"{label} {reported.MARKER}"),
            Cell("—")]


def training_table(records: list[Record]) -> Table:
    """Per agent, preset, protocol and task: final and best success, steps to 50% success."""
    rows = []
    for protocol in (p for p, spec in PROTOCOLS.items() if spec.trains):
        rows_of = groups(records, protocol)
        for key, runs in rows_of.items():
            task = key.task
            best = [max(r.data["evaluations"], key=lambda e: e["success_rate"]) for r in runs]
            ref = reference(rows_of, protocol, task)
            rows.append((_name_cells(key) + [
                Cell(protocol), Cell(task), Cell(str(len(runs)), len(runs)),
                eval_estimate([r.data["evaluations"][-1] for r in runs]).cell(),
                transfer_standard(records, runs, PROTOCOLS[protocol].train_steps),
                eval_estimate(best).cell(), mean_over_marks(runs), steps_to_half(runs),
                improvement(runs, ref, final), replay_cell(runs)], False))
    half = next(s for s, v in reported.CURVE if v >= 0.5)
    for protocol in CURVE_PROTOCOLS:
        steps = PROTOCOLS[protocol].train_steps
        curve = reported.curve_until(steps)
        top = max(curve, key=lambda point: point[1])
        mean = sum(v for _, v in curve) / len(curve)
        rows.append((_paper_cells(f"DreamerfD, the authors' curve at {steps // 1000}k") + [
            Cell(protocol), Cell(reported.CURVE_TASK), Cell("1"),
            Cell(f"{curve[-1][1]:.2f} (reported, {steps // 1000}k steps)", curve[-1][1]),
            Cell("—"), Cell(f"{top[1]:.2f} (at {top[0] // 1000}k)", top[1]), Cell(f"{mean:.2f}", mean),
            Cell(f"{half // 1000}k (beyond {steps // 1000}k)", half)]
            + [Cell("—")] * 2, True))
    for label, value_text, value in reported.TRAIN:
        rows.append((_paper_cells(label) + [Cell("paper-train"), Cell(TRANSFER_TASKS[0]),
                                            Cell("paper"), Cell(value_text, value)]
                     + [Cell("—")] * 6, True))
    return Table("Training", [*NAME_HEADERS, "protocol", "task", "seeds", "final success",
                              "final, standard needle, 100 episodes (transfer)",
                              "best success", "mean over marks", "steps to 50% (IQM curve)",
                              f"P(final > {REFERENCE})", REPLAY_HEADER], rows)


def eval_table(records: list[Record], protocol: str, title: str, labels: list[str],
               paper: dict[str, float]) -> Table:
    """Per agent and preset: success on each of an evaluation protocol's tasks, and overall."""
    spec = PROTOCOLS[protocol]
    rows_of = groups(records, protocol)
    rows = []
    for key, runs in rows_of.items():
        tasks = spec.tasks_for(key.task)  # the columns in the row's task version
        cells = [eval_estimate([evaluation_of(r, t) for r in runs]).cell() for t in tasks]
        ref = reference(rows_of, protocol, key.task)
        rows.append((_name_cells(key) + [Cell(key.task), Cell(str(len(runs)), len(runs))]
                     + cells + [estimate(task_matrix(runs, tasks)).cell(), improvement(
                         runs, ref, lambda rs, tasks=tasks: task_matrix(rs, tasks)), replay_cell(runs)],
                     False))
    rows.append((_paper_cells("DreamerfD") + [Cell(TRANSFER_TASKS[0]), Cell("paper")]
                 + [Cell(f"{paper[t]:.2f}", paper[t]) if t in paper else Cell("—")
                    for t in spec.eval_tasks] + [Cell("—")] * 3, True))
    return Table(title, [*NAME_HEADERS, "trained on", "seeds", *labels,
                         "IQM over all", f"P(> {REFERENCE})", REPLAY_HEADER], rows)


def apart(table: Table) -> tuple[Table, Table | None]:
    """``table`` without its unverified rows (no run replayed), and those rows as a table of
    their own (None: there are none); the paper's rows stay in the first."""
    column = table.headers.index(REPLAY_HEADER)
    unverified = [not paper and cells[column].text == UNVERIFIED for cells, paper in table.rows]
    if not any(unverified):
        return table, None
    kept = [row for row, out in zip(table.rows, unverified) if not out]
    rest = [row for row, out in zip(table.rows, unverified) if out]
    return (Table(table.title, table.headers, kept),
            Table(f"{table.title}: unverified rows", table.headers, rest))


def md_escape(text: str) -> str:
    """Escape text (every cell: submissions' strings among it) for a Markdown table cell.

    Whitespace becomes spaces, ``&`` an entity (no ``&#x202E;`` can take effect), and
    Markdown's punctuation is backslash-escaped.
    """
    text = re.sub(r"\s", " ", text).replace("\\", "\\\\").replace("&", "&amp;")
    return re.sub(r"([|<>`*_\[\]])", r"\\\1", text)


def markdown(table: Table) -> str:
    lines = [f"| {' | '.join(table.headers)} |", "|" + "---|" * len(table.headers)]
    lines += [f"| {' | '.join(md_escape(c.text) for c in cells)} |" for cells, _ in table.rows]
    return "\n".join(lines)


def html_table(table: Table) -> str:
    def cell(c: Cell) -> str:
        sort = "" if c.sort is None else f' data-sort="{json.dumps(float(c.sort))}"'
        return f"<td{sort}>{html.escape(c.text)}</td>"

    head = "".join(f'<th title="click to sort">{html.escape(h)}</th>' for h in table.headers)
    body = "\n".join(f'<tr{" class=paper" if paper else ""}>{"".join(map(cell, cells))}</tr>'
                     for cells, paper in table.rows)
    return (f'<table class="sortable">\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n'
            "</tbody>\n</table>")
