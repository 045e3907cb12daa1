"""The leaderboard's pages: ``README.md``, ``index.html``, ``figures/*.svg`` and ``paper.md`` (the
paper's table, :mod:`.paper_table`) from submissions.

:func:`render` gives every file's bytes, :func:`build` writes them (or checks them). The page's
style sheet, sorting script and HTML skeleton are the package files in ``static/``.
"""

from __future__ import annotations

import base64
import hashlib
import html
import os
from importlib import resources
from pathlib import Path
from string import Template

from ..agents.base import SUPERVISION
from ..atomic import write_atomic
from ..protocols.specs import PROTOCOLS
from . import paper_table, reported
from .cells import BOOTSTRAP_REPS, BOOTSTRAP_SEED, REFERENCE, groups
from .figures import EMA, bar_figure, curve_figure
from .submissions import Record, load_submissions
from .tables import (
    Table,
    apart,
    eval_table,
    html_table,
    markdown,
    task_label,
    training_table,
)

LEGEND = ("Cells with several seeds give the interquartile mean (IQM) of per-seed success "
          f"rates and a 95% stratified-bootstrap interval across seeds ({BOOTSTRAP_REPS} "
          f"replicates, seed {BOOTSTRAP_SEED}). A one-seed cell says \"1 seed\" and has no "
          "across-seed interval; its bracket is a 95% Wilson interval over that run's own "
          "episodes. Episodes of different seeds are never pooled. Final success is the last "
          "mark's (a training protocol's few episodes, 10 in quick-train); beside it, the same "
          "checkpoints on 100 fresh standard-needle episodes where a paper-transfer (else "
          "family-transfer) file of theirs exists. Within a protocol, v1 rows come before v0 "
          "rows; evaluation columns are in the row's task version. Best success is the "
          "maximum over evaluations (optimistic). Steps to 50% is the first evaluation at "
          f"which the IQM curve across seeds reaches 0.5. P(> {REFERENCE}) is the probability "
          f"that a run of the row's agent beats a run of {REFERENCE} (same protocol and task; "
          f"ties count half), averaged over tasks; — where no {REFERENCE} submission exists. "
          "Rows are grouped by supervision, what the row learns from: "
          + "; ".join(f"{k}: {v}" for k, v in SUPERVISION.items()) + ". Replay: "
          "\"replay-verified k/k\" where `needlebench leaderboard verify` rebuilt the agent "
          "from the checkpoint whose SHA-256 the file names and replayed k of its episodes, all "
          "as the file has them (a record in verifications/); \"without a digest\": files "
          "written before results named their checkpoint, tied to it by the replay alone; "
          "\"unverified\": no checkpoint was checked; those rows stand apart, below each table. "
          "An outside agent's row names its distribution, version and source digest (the "
          "first 10 hex digits of the SHA-256 of its package's files; a replay checks all "
          "three against the code installed).")
#: The evaluation protocols' sections, each protocol's with a ``board`` title: (protocol,
#: title, column labels, the paper's values).
EVAL_SECTIONS = tuple((p.id, p.board, list(p.labels) or [task_label(t) for t in p.eval_tasks],
                       reported.BY_PROTOCOL.get(p.id, {}))
                      for p in PROTOCOLS.values() if not p.trains and p.board)
CURVES = (f"Bold: the IQM across seeds smoothed by an EMA (factor {EMA}); faint: unsmoothed; "
          "band: min-max of the smoothed seeds; dashed: the authors' own DreamerfD curve on the "
          "standard needle (one seed, unsmoothed; reported, not reproduced here; "
          f"{reported.CURVE_SOURCE}).")
BARS = ("Bars: IQM across seeds with a 95% stratified-bootstrap interval (one seed: its success "
        "with a 95% Wilson interval over its episodes); hatched: the paper's reported values.")
Section = tuple[Table, list[tuple[str, str, bytes]], str]


class Stale(RuntimeError):
    """``build(check=True)`` found pages that differ from what the submissions give."""

    def __init__(self, files: list[str]):
        super().__init__("stale leaderboard pages (run `needlebench leaderboard build`): "
                         + ", ".join(files))
        self.files = files


def static(name: str) -> str:
    """A file of ``static/`` (package data), without its final newline."""
    text = resources.files(__package__).joinpath("static", name).read_text(encoding="utf-8")
    return text.removesuffix("\n")


def _sections(records: list[Record]) -> list[Section]:
    """(table, figures as (file name, caption, svg), note when there is no figure)."""
    curves = []
    for protocol in (p for p, spec in PROTOCOLS.items() if spec.trains):
        by_task: dict[str, dict] = {}
        for key, runs in groups(records, protocol).items():
            by_task.setdefault(key.task, {})[key] = runs
        if reported.curve_until(PROTOCOLS[protocol].train_steps):  # with or without runs
            by_task.setdefault(reported.CURVE_TASK, {})
        curves += [(f"curves--{protocol}--{task}.svg", f"Learning curves, {protocol} on {task}. "
                    + CURVES, curve_figure(rows, protocol, task))
                   for task, rows in by_task.items()]
    out = [(training_table(records), curves, "No training submissions yet: no learning curves.")]
    for protocol, title, labels, paper in EVAL_SECTIONS:
        figs = ([(f"{protocol}.svg", f"{title}. {BARS}",
                  bar_figure(records, protocol, labels, paper))]
                if groups(records, protocol) else [])
        out.append((eval_table(records, protocol, title, labels, paper), figs,
                    f"No {protocol} submissions yet: no figure."))
    return out


def _page(body: list[str]) -> str:
    js = static("sort.js")
    js_hash = base64.b64encode(hashlib.sha256(js.encode()).digest()).decode()
    csp = (f"default-src 'none'; img-src 'self' file:; style-src 'unsafe-inline'; "
           f"script-src 'sha256-{js_hash}'")
    return Template(static("page.html")).substitute(
        csp=csp, css=static("page.css"), body="\n".join(body), js=js) + "\n"


def render(records: list[Record]) -> dict[str, bytes]:
    """Every generated file (path relative to the leaderboard folder) and its bytes."""
    sections = _sections(records)
    files = {f"figures/{name}": svg for _, figs, _ in sections for name, _, svg in figs}
    n = len(records)
    intro = f"{n} submission{'s' * (n != 1)}. Submit with `needlebench leaderboard submit FILE`."
    intro_html = html.escape(intro).replace("`", "<code>", 1).replace("`", "</code>", 1)
    md = ["# NeedleBench leaderboard", "", intro, "", LEGEND, ""]
    body = [f"<h1>NeedleBench leaderboard</h1>\n<p>{intro_html}</p>",
            f'<p class="note">{html.escape(LEGEND)}</p>']
    for table, figs, note in sections:
        table, unverified = apart(table)
        md += [f"## {table.title}", "", markdown(table), ""]
        body += [f"<h2>{html.escape(table.title)}</h2>", html_table(table)]
        if unverified is not None:
            md += [f"### {unverified.title}", "", markdown(unverified), ""]
            body += [f"<h3>{html.escape(unverified.title)}</h3>", html_table(unverified)]
        for name, caption, _ in figs:
            md += [f"[![{caption}](figures/{name})](figures/{name})", ""]
            body.append(f'<figure><img src="figures/{html.escape(name)}" alt="'
                        f'{html.escape(caption)}"><figcaption>{html.escape(caption)}'
                        "</figcaption></figure>")
        if not figs:
            md += [note, ""]
            body.append(f'<p class="note">{html.escape(note)}</p>')
    files["README.md"] = "\n".join(md).encode()
    files["paper.md"] = paper_table.markdown(records).encode()
    files["index.html"] = _page(body).encode()
    return files


def build(dir: str | os.PathLike = Path("leaderboard"), check: bool = False) -> list[Path]:
    """Regenerate the pages from ``dir/submissions``; the paths written (or checked).

    ``check=True`` writes nothing and raises :class:`Stale` listing every page that differs
    from what would be generated (figures no longer generated included). Invalid submissions
    raise :class:`ValueError` with one line per problem, as does a folder that cannot be
    written.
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
    try:
        (dir / "figures").mkdir(parents=True, exist_ok=True)
        for name in extra:
            (dir / name).unlink()
        for name, content in files.items():
            if not (dir / name).is_file() or (dir / name).read_bytes() != content:
                write_atomic(dir / name, content)
    except OSError as exc:
        raise ValueError(f"cannot write the pages in {str(dir)!r}: {exc.strerror or exc}") \
            from None
    return [dir / name for name in files]
