"""The leaderboard: checked submissions in, deterministic pages (Markdown, HTML, SVG) out.

``<dir>/submissions/`` holds results files, each under a name derived from its content;
:func:`build` regenerates ``README.md``, ``index.html`` and ``figures/*.svg`` from them.
Every string taken from a submission is escaped before it reaches a page.
"""

from __future__ import annotations

import base64
import hashlib
import html
import io
import json
import os
import re
import shutil
import subprocess
import tempfile
import unicodedata
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..protocols.results import problems
from ..protocols.specs import PROTOCOLS, ROBUSTNESS_TASKS, TRANSFER_TASKS
from .stats import bootstrap_ci, iqm, probability_of_improvement, wilson

SUBMISSIONS = "submissions"
MAX_BYTES = 5_000_000
REFERENCE = "dreamerfd"  # probability of improvement is over this agent
EMA = 0.7  # learning curves: smoothed = EMA * previous + (1 - EMA) * current, as in the paper
BOOTSTRAP_REPS, BOOTSTRAP_SEED = 2000, 0
SVG_SALT = "needlebench-leaderboard"
PAPER = "(paper, reported, not reproduced here)"
PAPER_TRAIN = (("DreamerfD", "0.80 (reported, standard needle)", 0.80),
               ("DreamerV2", "≈ 0 at 140k steps (reported)", 0.0))
PAPER_TRANSFER = dict(zip(TRANSFER_TASKS, (0.80, 0.84, 0.68, 0.77, 0.72)))
PAPER_ROBUSTNESS = dict(zip(ROBUSTNESS_TASKS, (0.80, 0.78)))
NEEDLE_LABELS = [t.split("-")[1] for t in TRANSFER_TASKS]
NOISE_LABELS = ["noise 0", "noise 0.1", "noise 0.5"]


class Rejected(ValueError):
    """A submission refused; ``problems`` holds one line per reason."""

    def __init__(self, file: str, found: list[str]):
        super().__init__(f"{file}: " + "; ".join(found))
        self.problems = found


class Stale(RuntimeError):
    """``build(check=True)`` found pages that differ from what the submissions give."""

    def __init__(self, files: list[str]):
        super().__init__("stale leaderboard pages (run `needlebench leaderboard build`): "
                         + ", ".join(files))
        self.files = files


@dataclass(frozen=True)
class Record:
    """One valid submission: its file name and parsed results."""

    file: str
    data: dict

    @property
    def group(self) -> tuple[str, str, str, str]:
        """(protocol, task, agent, preset): the runs of one table row."""
        return run_id(self.data)[:4]

    @property
    def seed(self) -> int:
        return self.data["seeds"]["train"]


def run_id(data: dict) -> tuple[str, str, str, str, int]:
    """What identifies a run: protocol, task, agent name, preset and training seed."""
    return (data["protocol"], data["task"]["id"], data["agent"]["name"], data["agent"]["preset"],
            data["seeds"]["train"])


# ---- checking -------------------------------------------------------------------------------

def _no_constants(name: str) -> float:
    raise ValueError(f"{name} is not allowed (JSON has no NaN or Infinity)")


def _name_problems(data: object) -> list[str]:
    agent = data.get("agent") if isinstance(data, dict) else None
    found = []
    for field in ("name", "preset"):
        value = agent.get(field) if isinstance(agent, dict) else None
        if not isinstance(value, str):
            continue
        if "/" in value or "\\" in value:
            found.append(f"agent.{field} {value!r} contains a path separator")
        if any(unicodedata.category(c).startswith("C") for c in value):
            found.append(f"agent.{field} {value!r} contains control or format characters")
    return found  # lengths over 64 are schema errors


def check_bytes(raw: bytes) -> tuple[dict | None, list[str]]:
    """Parse and check a submission's bytes: (results or None, problems)."""
    if len(raw) > MAX_BYTES:
        return None, [f"file is larger than {MAX_BYTES} bytes"]
    try:
        data = json.loads(raw.decode("utf-8"), parse_constant=_no_constants)
    except UnicodeDecodeError as exc:
        return None, [f"not UTF-8 text: {exc}"]
    except RecursionError:
        return None, ["not valid JSON: nested too deeply"]
    except ValueError as exc:
        return None, [f"not valid JSON: {exc}"]
    found = problems(data) + _name_problems(data)
    return (None if found else data), found


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("._")[:64] or "_"


def canonical_name(data: dict, sha256: str) -> str:
    """``{agent}--{protocol}--{task}--s{seed}--{sha256[:10]}.json``, sanitised."""
    parts = (data["agent"]["name"], data["protocol"], data["task"]["id"])
    return "--".join(map(_slug, parts)) + f"--s{data['seeds']['train']}--{sha256[:10]}.json"


def _read(path: Path) -> bytes:
    with path.open("rb") as f:
        return f.read(MAX_BYTES + 1)


def load_submissions(dir: str | os.PathLike = "leaderboard"
                     ) -> tuple[list[Record], list[tuple[str, str]]]:
    """Valid submissions in ``dir/submissions`` and (file, problem) for every invalid one.

    Hidden files are ignored; a second file for the same run (agent, preset, protocol, task,
    seed) is invalid, as is a file whose name is not its canonical name.
    """
    sub = Path(dir) / SUBMISSIONS
    if not sub.is_dir():
        return [], [(str(sub), "no such directory")]
    records: list[Record] = []
    invalid: list[tuple[str, str]] = []
    for path in sorted(sub.iterdir()):
        if path.name.startswith("."):
            continue
        if path.is_symlink() or not path.is_file() or path.suffix != ".json":
            invalid.append((path.name, "not a regular .json file"))
            continue
        raw = _read(path)
        data, found = check_bytes(raw)
        if data is not None:
            sha = hashlib.sha256(raw).hexdigest()
            if path.name != canonical_name(data, sha):
                found.append(f"named {path.name!r}, its canonical name is "
                             f"{canonical_name(data, sha)!r}")
            found += [f"the same run as {r.file} (agent, preset, protocol, task, seed)"
                      for r in records if run_id(r.data) == run_id(data)]
            if not found:
                records.append(Record(path.name, data))
        invalid += [(path.name, p) for p in found]
    return records, invalid


def validate(dir: str | os.PathLike = "leaderboard") -> list[str]:
    """Every problem of every submission file, one line each (empty: all valid)."""
    return [f"{file}: {problem}" for file, problem in load_submissions(dir)[1]]


def _write_atomic(path: Path, content: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(content)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def submit(file: str | os.PathLike, dir: str | os.PathLike = "leaderboard") -> Path:
    """Check a results file and copy it, byte for byte, into ``dir/submissions``.

    Raises :class:`Rejected` (and writes nothing) for an oversize, unreadable or invalid file,
    one that repeats an existing submission's content, or a run already submitted.
    """
    file = Path(file)
    if not file.is_file():
        raise Rejected(str(file), ["not a regular file"])
    raw = _read(file)
    data, found = check_bytes(raw)
    if found:
        raise Rejected(str(file), found)
    sha = hashlib.sha256(raw).hexdigest()
    sub = Path(dir) / SUBMISSIONS
    others = [p for p in sorted(sub.iterdir()) if p.is_file()] if sub.is_dir() else []
    found = [f"the same content as {p.name}" for p in others
             if hashlib.sha256(_read(p)).hexdigest() == sha]
    found = found or [f"this run (agent, preset, protocol, task, seed) is already {r.file}; "
                      "remove that file to replace it" for r in load_submissions(dir)[0]
                      if run_id(r.data) == run_id(data)]
    if found:
        raise Rejected(str(file), found)
    sub.mkdir(parents=True, exist_ok=True)
    target = sub / canonical_name(data, sha)
    _write_atomic(target, raw)
    return target


# ---- statistics per table cell ---------------------------------------------------------------

@dataclass(frozen=True)
class Estimate:
    """IQM across seeds with a stratified-bootstrap 95% CI; one seed: its own value, with a
    Wilson interval over its episodes when ``episodes`` = (successes, n) is known."""

    value: float
    seeds: int
    low: float | None = None
    high: float | None = None
    episodes: tuple[int, int] | None = None

    def text(self) -> str:
        if self.seeds > 1:
            return f"{self.value:.2f} [{self.low:.2f}, {self.high:.2f}], {self.seeds} seeds"
        if self.episodes is None:
            return f"{self.value:.2f}, 1 seed"
        s, n = self.episodes
        return f"{self.value:.2f} ({s}/{n} ep., Wilson [{self.low:.2f}, {self.high:.2f}]), 1 seed"


def estimate(matrix: np.ndarray, episodes: tuple[int, int] | None = None) -> Estimate:
    """Aggregate a (seeds x tasks) matrix of per-run success rates."""
    if len(matrix) > 1:
        low, high = bootstrap_ci(matrix, iqm, BOOTSTRAP_REPS, BOOTSTRAP_SEED)
        return Estimate(iqm(matrix), len(matrix), low, high)
    if episodes is None:
        return Estimate(iqm(matrix), 1)
    return Estimate(float(matrix.mean()), 1, *wilson(*episodes), episodes=episodes)


def _eval_estimate(evals: list[dict]) -> Estimate:
    """Success on one evaluation per seed."""
    ep = evals[0]["episodes"]
    return estimate(np.array([[e["success_rate"]] for e in evals]),
                    (sum(x["success"] for x in ep), len(ep)))


def _groups(records: list[Record], protocol: str) -> dict[tuple, list[Record]]:
    out: dict[tuple, list[Record]] = {}
    for r in sorted(records, key=lambda r: (r.group, r.seed)):
        if r.data["protocol"] == protocol:
            out.setdefault(r.group, []).append(r)
    return out


def _task_matrix(runs: list[Record], tasks: tuple[str, ...]) -> np.ndarray:
    return np.array([[next(e["success_rate"] for e in r.data["evaluations"] if e["task"] == t)
                      for t in tasks] for r in runs])


def _reference(groups: dict[tuple, list[Record]], protocol: str, task: str
               ) -> list[Record] | None:
    """The dreamerfd runs with the most seeds (ties: first preset by name)."""
    refs = [runs for (p, t, a, _), runs in groups.items()
            if (p, t, a) == (protocol, task, REFERENCE)]
    return max(refs, key=len) if refs else None


def _improvement(runs: list[Record], ref: list[Record] | None,
                 scores: Callable[[list[Record]], np.ndarray]) -> Cell:
    """P(a run of ``runs`` beats a run of the reference), from (seeds x tasks) scores."""
    if ref is None:
        return Cell("—")
    if runs is ref:
        return Cell("reference")
    x, y = scores(runs), scores(ref)
    p = probability_of_improvement(x, y)
    return Cell(f"{p:.2f} ({len(x)} vs {len(y)} seeds)", p)


# ---- tables --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Cell:
    text: str
    sort: float | None = None


@dataclass(frozen=True)
class Table:
    title: str
    headers: list[str]
    rows: list[tuple[list[Cell], bool]]  # (cells, is a paper-reported row)


def _est(e: Estimate) -> Cell:
    return Cell(e.text(), e.value)


def _name_cells(agent: str, preset: str) -> list[Cell]:
    return [Cell(agent), Cell(preset)]


def _paper_cells(label: str) -> list[Cell]:
    return [Cell(f"{label} {PAPER}"), Cell("—")]


def _final(runs: list[Record]) -> np.ndarray:
    return np.array([[r.data["evaluations"][-1]["success_rate"]] for r in runs])


def _steps_to_half(runs: list[Record]) -> Cell:
    """First evaluation step at which the IQM curve across seeds reaches 0.5."""
    steps, curve = _curves(runs)
    agg = [iqm(curve[:, i]) for i in range(curve.shape[1])]
    hit = next((int(s) for s, v in zip(steps, agg) if v >= 0.5), None)
    reached = f" ({sum(bool((c >= 0.5).any()) for c in curve)}/{len(runs)} seeds reach 0.5)"
    if hit is None:
        return Cell("never" + reached, float("inf"))
    return Cell(f"{hit:,}{reached}", hit)


def training_table(records: list[Record]) -> Table:
    """Per agent, preset, protocol and task: final and best success, steps to 50% success."""
    rows = []
    for protocol in (p for p, spec in PROTOCOLS.items() if spec.trains):
        groups = _groups(records, protocol)
        for (_, task, agent, preset), runs in groups.items():
            best = [max(r.data["evaluations"], key=lambda e: e["success_rate"]) for r in runs]
            ref = _reference(groups, protocol, task)
            rows.append((_name_cells(agent, preset) + [
                Cell(protocol), Cell(task), Cell(str(len(runs)), len(runs)),
                _est(_eval_estimate([r.data["evaluations"][-1] for r in runs])),
                _est(_eval_estimate(best)), _steps_to_half(runs),
                _improvement(runs, ref, _final)], False))
    for label, final, value in PAPER_TRAIN:
        rows.append((_paper_cells(label) + [Cell("paper-train"), Cell(TRANSFER_TASKS[0]),
                                            Cell("paper"), Cell(final, value)]
                     + [Cell("—")] * 3, True))
    return Table("Training", ["agent", "preset", "protocol", "task", "seeds", "final success",
                              "best success", "steps to 50% (IQM curve)",
                              f"P(final > {REFERENCE})"], rows)


def _eval_table(records: list[Record], protocol: str, title: str, labels: list[str],
                paper: dict[str, float]) -> Table:
    tasks = PROTOCOLS[protocol].eval_tasks
    groups = _groups(records, protocol)
    rows = []
    for (_, trained, agent, preset), runs in groups.items():
        matrix = _task_matrix(runs, tasks)
        cells = [_est(_eval_estimate([next(e for e in r.data["evaluations"] if e["task"] == t)
                                      for r in runs])) for t in tasks]
        ref = _reference(groups, protocol, trained)
        rows.append((_name_cells(agent, preset) + [Cell(trained), Cell(str(len(runs)), len(runs))]
                     + cells + [_est(estimate(matrix)), _improvement(
                         runs, ref, lambda rs: _task_matrix(rs, tasks))], False))
    rows.append((_paper_cells("DreamerfD") + [Cell(TRANSFER_TASKS[0]), Cell("paper")]
                 + [Cell(f"{paper[t]:.2f}", paper[t]) if t in paper else Cell("—")
                    for t in tasks] + [Cell("—")] * 2, True))
    return Table(title, ["agent", "preset", "trained on", "seeds", *labels,
                         "IQM over all", f"P(> {REFERENCE})"], rows)


def md_escape(text: str) -> str:
    """Escape text (every cell: submissions' strings among it) for a Markdown table cell."""
    text = re.sub(r"\s", " ", text).replace("\\", "\\\\")
    return re.sub(r"([|<>`*_\[\]])", r"\\\1", text)


def _markdown(table: Table) -> str:
    lines = [f"| {' | '.join(table.headers)} |", "|" + "---|" * len(table.headers)]
    lines += [f"| {' | '.join(md_escape(c.text) for c in cells)} |" for cells, _ in table.rows]
    return "\n".join(lines)


def _html_table(table: Table) -> str:
    def cell(c: Cell) -> str:
        sort = "" if c.sort is None else f' data-sort="{json.dumps(float(c.sort))}"'
        return f"<td{sort}>{html.escape(c.text)}</td>"

    head = "".join(f'<th title="click to sort">{html.escape(h)}</th>' for h in table.headers)
    body = "\n".join(f'<tr{" class=paper" if paper else ""}>{"".join(map(cell, cells))}</tr>'
                     for cells, paper in table.rows)
    return (f'<table class="sortable">\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n'
            "</tbody>\n</table>")


# ---- figures -------------------------------------------------------------------------------

def ema(values: np.ndarray, factor: float = EMA) -> np.ndarray:
    """Exponential moving average: ``s[t] = factor * s[t-1] + (1 - factor) * x[t]``."""
    out = np.empty(len(values))
    for i, v in enumerate(values):
        out[i] = v if i == 0 else factor * out[i - 1] + (1 - factor) * v
    return out


def _curves(runs: list[Record]) -> tuple[np.ndarray, np.ndarray]:
    """(eval steps, success rate per seed and step)."""
    steps = np.array([e["step"] for e in runs[0].data["evaluations"]])
    return steps, np.array([[e["success_rate"] for e in r.data["evaluations"]] for r in runs])


def _label(agent: str, preset: str, seeds: int, extra: str = "") -> str:
    text = f"{agent} ({preset}){extra}, {seeds} seed{'s' * (seeds > 1)}".replace("$", r"\$")
    return " " + text if text.startswith("_") else text  # matplotlib hides "_" labels


def _svg(fig) -> bytes:
    import matplotlib

    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": SVG_SALT, "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    return buf.getvalue()


def _new_figure(width: float = 7.0, height: float = 4.0):
    from matplotlib.figure import Figure  # no pyplot: no global backend or state

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.add_subplot()


def curve_figure(groups: dict[tuple, list[Record]], protocol: str, task: str) -> bytes:
    """Learning curves: IQM across seeds (raw faint, EMA-smoothed bold), min-max seed band."""
    fig, ax = _new_figure()
    for i, ((_, _, agent, preset), runs) in enumerate(groups.items()):
        steps, rates = _curves(runs)
        colour = f"C{i % 10}"
        centre = np.array([iqm(rates[:, j]) for j in range(rates.shape[1])])
        ax.plot(steps, centre, color=colour, alpha=0.25, linewidth=1)
        ax.plot(steps, ema(centre), color=colour, linewidth=2,
                label=_label(agent, preset, len(runs)))
        if len(runs) > 1:
            smooth = np.array([ema(r) for r in rates])
            ax.fill_between(steps, smooth.min(0), smooth.max(0), color=colour, alpha=0.15,
                            linewidth=0)
    ax.set(title=f"{protocol} on {task}", xlabel="environment steps", ylabel="success rate",
           ylim=(-0.02, 1.02))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _svg(fig)


def bar_figure(records: list[Record], protocol: str, labels: list[str],
               paper: dict[str, float]) -> bytes:
    """Success per evaluation task and agent with 95% intervals; the paper's values hatched."""
    tasks = PROTOCOLS[protocol].eval_tasks
    groups = _groups(records, protocol)
    fig, ax = _new_figure(8.0, 4.0)
    width = 0.8 / (len(groups) + 1)
    x = np.arange(len(tasks))
    for i, ((_, trained, agent, preset), runs) in enumerate(groups.items()):
        ests = [_eval_estimate([next(e for e in r.data["evaluations"] if e["task"] == t)
                                for r in runs]) for t in tasks]
        value = np.array([e.value for e in ests])
        err = np.array([[e.value - e.low, e.high - e.value] for e in ests]).T
        ax.bar(x + i * width, value, width, yerr=err, capsize=2, color=f"C{i % 10}",
               label=_label(agent, preset, len(runs), f" ← {trained}"))
    known = [j for j, t in enumerate(tasks) if t in paper]
    ax.bar(x[known] + len(groups) * width, [paper[tasks[j]] for j in known], width,
           color="white", edgecolor="grey", hatch="//", label=f"DreamerfD {PAPER}")
    ax.set_xticks(x + width * len(groups) / 2, labels)
    ax.set(title=protocol, ylabel="success rate", ylim=(0, 1.05))
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=8, ncol=2)
    return _svg(fig)


# ---- pages ---------------------------------------------------------------------------------

LEGEND = ("Cells with several seeds give the interquartile mean (IQM) of per-seed success "
          f"rates and a 95% stratified-bootstrap interval across seeds ({BOOTSTRAP_REPS} "
          f"replicates, seed {BOOTSTRAP_SEED}). A one-seed cell says \"1 seed\" and has no "
          "across-seed interval; its bracket is a 95% Wilson interval over that run's own "
          "episodes. Episodes of different seeds are never pooled. Best success is the "
          "maximum over evaluations (optimistic). Steps to 50% is the first evaluation at "
          f"which the IQM curve across seeds reaches 0.5. P(> {REFERENCE}) is the probability "
          f"that a run of the row's agent beats a run of {REFERENCE} (same protocol and task; "
          f"ties count half), averaged over tasks; — where no {REFERENCE} submission exists.")
CURVES = (f"Bold: the IQM across seeds smoothed by an EMA (factor {EMA}); faint: unsmoothed; "
          "band: min-max of the smoothed seeds.")
BARS = ("Bars: IQM across seeds with a 95% stratified-bootstrap interval (one seed: its success "
        "with a 95% Wilson interval over its episodes); hatched: the paper's reported values.")
SORT_JS = """document.querySelectorAll("table.sortable th").forEach((th, i) => {
  th.addEventListener("click", () => {
    const body = th.closest("table").tBodies[0], asc = th.dataset.dir !== "asc";
    th.closest("tr").querySelectorAll("th").forEach(h => delete h.dataset.dir);
    th.dataset.dir = asc ? "asc" : "desc";
    const key = td => td.dataset.sort !== undefined ? parseFloat(td.dataset.sort) : td.textContent;
    Array.from(body.rows).sort((a, b) => {
      const x = key(a.cells[i]), y = key(b.cells[i]);
      if (typeof x !== typeof y) return typeof x === "number" ? -1 : 1;  // text last
      const c = typeof x === "number" ? x - y || 0 : x.localeCompare(y);
      return asc ? c : -c;
    }).forEach(r => body.appendChild(r));
  });
});"""
CSS = """body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1400px;padding:0 1em;
color:#222}table{border-collapse:collapse;margin:1em 0;font-size:.85em}
th,td{border:1px solid #ccc;padding:.3em .5em;text-align:left;vertical-align:top}
th{background:#f0f0f0;cursor:pointer;user-select:none}th[data-dir=asc]::after{content:" ▲"}
th[data-dir=desc]::after{content:" ▼"}tr.paper{font-style:italic;background:#fafae8}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #eee}p.note{color:#555}"""


def _sections(records: list[Record]) -> list[tuple[Table, list[tuple[str, str, bytes]], str]]:
    """(table, figures as (file name, caption, svg), note when there is no figure)."""
    curves = []
    for protocol in (p for p, spec in PROTOCOLS.items() if spec.trains):
        by_task: dict[str, dict] = {}
        for key, runs in _groups(records, protocol).items():
            by_task.setdefault(key[1], {})[key] = runs
        curves += [(f"curves--{protocol}--{task}.svg", f"Learning curves, {protocol} on {task}. "
                    + CURVES, curve_figure(groups, protocol, task))
                   for task, groups in by_task.items()]
    out = [(training_table(records), curves, "No training submissions yet: no learning curves.")]
    for protocol, title, labels, paper in (
            ("paper-transfer", "Transfer (paper-transfer)", NEEDLE_LABELS, PAPER_TRANSFER),
            ("paper-robustness", "Robustness to depth noise (paper-robustness)", NOISE_LABELS,
             PAPER_ROBUSTNESS)):
        figs = ([(f"{protocol}.svg", f"{title}. {BARS}",
                  bar_figure(records, protocol, labels, paper))]
                if _groups(records, protocol) else [])
        out.append((_eval_table(records, protocol, title, labels, paper), figs,
                    f"No {protocol} submissions yet: no figure."))
    return out


def render(records: list[Record]) -> dict[str, bytes]:
    """Every generated file (path relative to the leaderboard folder) and its bytes."""
    sections = _sections(records)
    files = {f"figures/{name}": svg for _, figs, _ in sections for name, _, svg in figs}
    n = len(records)
    intro = f"{n} submission{'s' * (n != 1)}. Submit with `needlebench leaderboard submit FILE`."
    intro_html = html.escape(intro).replace("`", "<code>", 1).replace("`", "</code>", 1)
    md = ["# NeedleBench leaderboard", "", "![leaderboard screenshot](screenshot.png)", "",
          intro, "", LEGEND, ""]
    body = [f"<h1>NeedleBench leaderboard</h1>\n<p>{intro_html}</p>",
            f'<p class="note">{html.escape(LEGEND)}</p>']
    for table, figs, note in sections:
        md += [f"## {table.title}", "", _markdown(table), ""]
        body += [f"<h2>{html.escape(table.title)}</h2>", _html_table(table)]
        for name, caption, _ in figs:
            md += [f"[![{caption}](figures/{name})](figures/{name})", ""]
            body.append(f'<figure><img src="figures/{html.escape(name)}" alt="'
                        f'{html.escape(caption)}"><figcaption>{html.escape(caption)}'
                        "</figcaption></figure>")
        if not figs:
            md += [note, ""]
            body.append(f'<p class="note">{html.escape(note)}</p>')
    js_hash = base64.b64encode(hashlib.sha256(SORT_JS.encode()).digest()).decode()
    csp = (f"default-src 'none'; img-src 'self' file:; style-src 'unsafe-inline'; "
           f"script-src 'sha256-{js_hash}'")
    page = ("<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f'<meta http-equiv="Content-Security-Policy" content="{csp}">\n'
            '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>NeedleBench leaderboard</title>\n<style>\n{CSS}\n</style>\n</head>\n"
            "<body>\n" + "\n".join(body) + f"\n<script>{SORT_JS}</script>\n</body>\n</html>\n")
    files["README.md"] = "\n".join(md).encode()
    files["index.html"] = page.encode()
    return files


def build(dir: str | os.PathLike = Path("leaderboard"), check: bool = False) -> list[Path]:
    """Regenerate the pages from ``dir/submissions``; the paths written (or checked).

    ``check=True`` writes nothing and raises :class:`Stale` listing every page that differs
    from what would be generated (figures no longer generated included). Invalid submissions
    raise :class:`ValueError` with one line per problem.
    """
    dir = Path(dir)
    records, invalid = load_submissions(dir)
    if invalid:
        raise ValueError("invalid submissions:\n" + "\n".join(f"{f}: {p}" for f, p in invalid))
    files = render(records)
    extra = sorted(p.relative_to(dir).as_posix() for p in (dir / "figures").glob("*.svg")
                   if p.relative_to(dir).as_posix() not in files)
    if check:
        stale = [name for name, content in files.items()
                 if not (dir / name).is_file() or (dir / name).read_bytes() != content]
        if stale or extra:
            raise Stale(sorted(stale) + [f"{name} (no longer generated)" for name in extra])
        return [dir / name for name in files]
    (dir / "figures").mkdir(parents=True, exist_ok=True)
    for name in extra:
        (dir / name).unlink()
    for name, content in files.items():
        if not (dir / name).is_file() or (dir / name).read_bytes() != content:
            _write_atomic(dir / name, content)
    return [dir / name for name in files]


# ---- headless browser ----------------------------------------------------------------------

def chromium() -> str | None:
    """The Chromium executable, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser") or (
        "/usr/bin/chromium" if Path("/usr/bin/chromium").is_file() else None)


def _chromium(html_path: str | os.PathLike, *flags: str, timeout: float = 60) -> str:
    exe = chromium()
    if exe is None:
        raise FileNotFoundError("chromium is not installed")
    with tempfile.TemporaryDirectory() as profile:
        done = subprocess.run(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--no-first-run", f"--user-data-dir={profile}",
             *flags, Path(html_path).resolve().as_uri()],
            capture_output=True, text=True, timeout=timeout, cwd=profile)
    if done.returncode:
        raise RuntimeError(f"chromium failed ({done.returncode}): {done.stderr[-2000:]}")
    return done.stdout


def dump_dom(html_path: str | os.PathLike) -> str:
    """The DOM of a page after headless Chromium has rendered it."""
    return _chromium(html_path, "--dump-dom")


def screenshot(html_path: str | os.PathLike, png_path: str | os.PathLike,
               size: tuple[int, int] = (1200, 1600)) -> Path:
    """Render a page with headless Chromium to a PNG (e.g. ``leaderboard/screenshot.png``)."""
    png_path = Path(png_path).resolve()
    _chromium(html_path, f"--screenshot={png_path}", f"--window-size={size[0]},{size[1]}",
              "--hide-scrollbars")
    if not png_path.is_file():
        raise RuntimeError(f"chromium wrote no screenshot to {png_path}")
    return png_path
