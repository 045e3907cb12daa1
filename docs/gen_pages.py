"""Generate the site's pages at build time (``mkdocs-gen-files`` runs this on every build).

From the code and the committed data, never typed by hand:

- ``tasks/<needle>.md``: one task card per needle family (``sitegen/tasks.py``);
- ``agents/<name>.md``: one page per agent of ``needlebench.agents.registry.AGENTS`` (its
  declaration's description, presets, settable keys, supervision) with its leaderboard rows
  (``leaderboard/submissions``, through ``needlebench.leaderboard.tables``) and the command
  that reproduces each;
- ``leaderboard/index.md``: the leaderboard page itself (``needlebench.leaderboard.pages``), and
  ``leaderboard/paper.md``, the paper's table beside needlebench's (``.paper_table``);
- the ``<!-- gen:NAME -->`` markers and ``{{ name }}`` values of the hand-written pages
  (protocols table, results schema, the fidelity and speed pages from ``docs/data/*.json``:
  ``sitegen/``), and ``SUMMARY.md`` (the navigation, excluded from the pages).
"""

from __future__ import annotations

import inspect
import io
import re
import sys
import tokenize
from pathlib import Path

import mkdocs_gen_files
from mkdocs.structure.files import InclusionLevel

import needlebench  # noqa: F401  (registers the tasks)
from needlebench.agents import registry
from needlebench.agents.base import SUPERVISION
from needlebench.leaderboard import pages
from needlebench.leaderboard.cells import REFERENCE, eval_estimate, groups
from needlebench.leaderboard.submissions import load_submissions
from needlebench.leaderboard.tables import Table, eval_table, markdown, training_table
from needlebench.protocols.names import run_name
from needlebench.protocols.specs import PROTOCOLS
from needlebench.tasks.registry import version_of

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS))
from sitegen import fidelity, speed, values  # noqa: E402
from sitegen.markdown import fill, md_table, rst  # noqa: E402
from sitegen.protocols import protocols_table, schema_text  # noqa: E402
from sitegen.tasks import ENV_DOC, FAMILIES, family_title, state_table, task_page, tasks_index  # noqa: E402

BOARD = ROOT / "leaderboard"
records, invalid = load_submissions(BOARD)
if invalid:
    raise SystemExit("invalid leaderboard submissions:\n"
                     + "\n".join(f"{f}: {p}" for f, p in invalid))


def write(path: str, text: str) -> None:
    with mkdocs_gen_files.open(path, "w") as f:
        f.write(text.rstrip() + "\n")


# ---- agents --------------------------------------------------------------------------------

def field_comments(cls: type) -> dict[str, str]:
    """A dataclass's fields' trailing ``# comments`` in its source."""
    out: dict[str, str] = {}
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return out
    tokens = list(tokenize.generate_tokens(io.StringIO(source).readline))
    for tok in tokens:
        if tok.type == tokenize.COMMENT:
            line = tok.line.strip()
            m = re.match(r"^(\w+)\s*:", line)
            if m and not line.startswith("#"):
                out[m.group(1)] = tok.string.lstrip("# ").strip()
    return out


def default_text(spec) -> str:
    if not spec.presets:
        return "—"
    if callable(spec.default_preset):  # its docstring says how it picks
        return inspect.getdoc(spec.default_preset)
    return f"`{spec.default()}`"


def command(key, seeds: list[int], trained_steps: int | None, config_hash: str) -> str:
    """The shell commands that reproduce one row (``key``: its RowKey) over ``seeds``."""
    loop = len(seeds) > 1
    seed = "$s" if loop else str(seeds[0])
    overrides = dict(item.split("=", 1) for item in key.overrides.split("; ")) \
        if key.overrides else {}
    flags = f" --preset {key.preset}" + "".join(f" --set {k}={v}" for k, v in overrides.items())
    if PROTOCOLS[key.protocol].trains:
        lines = [f"needlebench run --agent {key.agent} --protocol {key.protocol} "
                 f"--task {key.task}{flags} --seed {seed}"]
    else:
        train = next((p for p, s in PROTOCOLS.items() if s.trains
                      and s.train_steps == trained_steps), "quick-train")
        name = run_name(key.agent, key.task, train, seed, config_hash if overrides else None)
        lines = [f"needlebench run --agent {key.agent} --protocol {train} --task {key.task}"
                 f"{flags} --seed {seed}  # skipped when done",
                 f"needlebench eval --checkpoint runs/{name}/checkpoint --protocol {key.protocol}"]
    if loop:
        return "\n".join([f"for s in {' '.join(map(str, seeds))}; do",
                          *("  " + line for line in lines), "done"])
    return "\n".join(lines)


def agent_rows(name: str) -> list[tuple[Table, list[str]]]:
    """This agent's rows of every leaderboard table, each table with the commands that
    reproduce its rows (in the rows' order)."""
    mine = [r for r in records if r.data["agent"]["name"] == name]
    sections = [(training_table(records), [p for p, s in PROTOCOLS.items() if s.trains])]
    sections += [(eval_table(records, p, title, labels, paper), [p])
                 for p, title, labels, paper in pages.EVAL_SECTIONS]
    out = []
    for table, protocols in sections:
        rows = [(c, paper) for c, paper in table.rows if not paper and c[1].text == name]
        if not rows:
            continue
        cmds = [command(key, [r.seed for r in runs], runs[0].data["agent"].get("trained_steps"),
                        runs[0].data["agent"]["config_hash"])
                for protocol in protocols for key, runs in groups(mine, protocol).items()]
        out.append((Table(table.title, table.headers, rows), cmds))
    return out


def agent_page(name: str, spec) -> str:
    lines = [f"# `{name}`", "", spec.description, "",
             md_table(["family", "supervision (default config)", "presets", "default preset"],
                      [[spec.family, f"`{spec.supervision({})}`",
                        ", ".join(f"`{p}`" for p in spec.presets) or "—", default_text(spec)]]),
             "", "Supervision is what the agent learns from ("
             + ", ".join(f"`{k}`: {v}" for k, v in SUPERVISION.items()) + ").",
             ""]
    if spec.variant:
        lines += ["Its overlay on every preset: "
                  + ", ".join(f"`{k}={v!r}`" for k, v in spec.variant.items()) + ".", ""]
    other = [p for p in spec.presets if p not in ("smoke", "tiny")  # the quick start's, tests'
             and p != (spec.default() if spec.default else None)]
    lines += ["## Run it", "", "```bash",
              f"needlebench run --agent {name} --protocol smoke",
              f"needlebench run --agent {name} --protocol quick-train --seed 0"
              + (" --preset " + other[-1] + "  # another preset" if other else ""),
              f"needlebench list --agent {name}  # the presets and keys below", "```", ""]
    if spec.presets:
        fields = {p: spec.fields(p) for p in spec.presets}
        keys = list(fields[spec.presets[0]])
        comments = field_comments(type(spec.configs(spec.presets[0])))
        rows = [[f"`{k}`"] + [f"`{fields[p][k]!r}`" for p in spec.presets] + [comments.get(k, "")]
                for k in keys]
        lines += ["## Presets and settable keys", "",
                  "Every key is settable with `--set key=value` (typed like the preset's value, "
                  "applied on top of the preset); overrides are recorded in the results file "
                  "and give the run its own directory and leaderboard row.", "",
                  md_table(["key", *[f"`{p}`" for p in spec.presets], "note"], rows), ""]
    else:
        lines += ["No hyperparameters: no presets, nothing to `--set`.", ""]
    lines += ["## Leaderboard", ""]
    tables = agent_rows(name)
    if not tables:
        lines += ["No submissions yet.", ""]
    for table, cmds in tables:
        lines += [f"### {table.title}", "", markdown(table), "",
                  "Reproduce (one-thread runs; the rows' order):", "", "```bash",
                  "\n\n".join(cmds), "```", ""]
    if name == REFERENCE:
        paper = [(c, p) for c, p in training_table(records).rows if p]
        lines += ["### The paper's reported numbers", "",
                  "As the leaderboard shows them beside ours (reported, not reproduced here; "
                  "the curve's source is in the [leaderboard](../leaderboard/index.md)'s "
                  "captions).", "",
                  markdown(Table("paper", training_table(records).headers, paper)), ""]
    return "\n".join(lines)


def agents_index() -> str:
    """Per agent and task version: its quick-train rows on the standard needle (final success
    as the leaderboard's training table computes it, and the runs' wall time from their files)."""
    final: dict[tuple[str, str], list[str]] = {}
    for key, runs in groups(records, "quick-train").items():
        if not key.task.startswith("NeedlePick-Standard-v"):
            continue
        wall = [r.data["wall_time_s"] / 60 for r in runs if r.data.get("wall_time_s")]
        span = f"{min(wall):.1f}" if f"{min(wall):.1f}" == f"{max(wall):.1f}" else \
            f"{min(wall):.1f}–{max(wall):.1f}"
        score = eval_estimate([r.data["evaluations"][-1] for r in runs]).text()
        final.setdefault((key.agent, f"v{version_of(key.task)}"), []).append(
            f"{score} (`{key.variant}`; {span} min a run)")
    rows = [[f"[`{n}`]({n}.md)", f"`{s.supervision({})}`", s.family,
             ", ".join(f"`{p}`" for p in s.presets) or "—"]
            + ["<br>".join(final.get((n, v), [])) or "—" for v in ("v1", "v0")]
            for n, s in registry.AGENTS.items()]
    return md_table(["agent", "supervision", "family", "presets",
                     "quick-train final success, `NeedlePick-Standard-v1` (preset; training "
                     "wall time)", "the same on `-v0`"], rows)


# ---- write everything ----------------------------------------------------------------------

for needle, ids in FAMILIES.items():
    for picture in (f"{needle}-dsa.png", f"{needle}-camera.png", f"{needle}.gif"):
        if not (DOCS / "images/tasks" / picture).is_file():
            raise SystemExit(f"no {picture} of needle {needle!r}: run python docs/render_images.py")
    write(f"tasks/{needle}.md", task_page(needle, ids))
for name, spec in registry.AGENTS.items():
    write(f"agents/{name}.md", agent_page(name, spec))

board = pages.render(records)
write("leaderboard/index.md", board["README.md"].decode())
for path, content in board.items():
    if path != "README.md":
        with mkdocs_gen_files.open(f"leaderboard/{'board.html' if path == 'index.html' else path}",
                                   "wb") as f:
            f.write(content)
write("leaderboard/paper.md", board["paper.md"].decode())

MARKERS = {
    "tasks-table": tasks_index,
    "env-arguments": lambda: ENV_DOC["Arguments"],
    "env-starting-state": lambda: ENV_DOC["Starting State"],
    "env-actions": lambda: ENV_DOC["Action Space"],
    "env-rewards": lambda: ENV_DOC["Rewards"],
    "dsa-doc": lambda: rst(inspect.getdoc(__import__("needlebench.tasks.dsa",
                                                     fromlist=["x"]))),
    "clutch-doc": lambda: rst(inspect.getdoc(__import__("needlebench.tasks.wrappers",
                                                        fromlist=["x"]).VirtualClutch)),
    "agents-table": agents_index,
    "protocols-table": protocols_table,
    "results-schema": schema_text,
    "leaderboard-legend": lambda: pages.LEGEND,
    "state-fields": state_table,
    "supervision-table": lambda: md_table(["supervision", "what the row learns from"],
                                          [[f"`{k}`", v] for k, v in SUPERVISION.items()]),
    **fidelity.markers(DOCS / "data/fidelity.json"),
    **speed.markers(DOCS / "data/speed"),
}
VALUES = {**values.values(), **fidelity.values(DOCS / "data/fidelity.json")}
for page in sorted(DOCS.rglob("*.md")):
    text = page.read_text()
    if "<!-- gen:" in text or "{{" in text:
        write(page.relative_to(DOCS).as_posix(), fill(text, MARKERS, VALUES))

SUMMARY = ["* [Home](index.md)",
           "* Tasks", "    * [Overview](tasks/index.md)",
           *[f"    * [{family_title(n)}](tasks/{n}.md)" for n in FAMILIES],
           "    * [Task versions: v1 against v0](fidelity.md)",
           "* [Observations](observations.md)",
           "* Agents", "    * [Overview](agents/index.md)",
           *[f"    * [{n}](agents/{n}.md)" for n in registry.AGENTS],
           "* [Protocols and results](protocols.md)",
           "* [Sweeps](sweeps.md)",
           "* Leaderboard", "    * [Tables](leaderboard/index.md)",
           "    * [The paper's table](leaderboard/paper.md)",
           "    * [Submit and verify](submit.md)",
           "* [Speed](speed.md)",
           "* [Your agent](your-agent.md)",
           "* [Contributing](contributing.md)",
           "* API reference", *[f"    * [{m}](api/{m}.md)" for m in
                                ("needlebench", "needlebench.agents", "needlebench.protocols",
                                 "needlebench.tasks")],
           "* Lab notes (maintainers)", "    * [The reference agent](reference-agent.md)",
           "    * [The cloners](cloning.md)", "    * [Task v1](v1-notes.md)",
           "    * [Verification](verification.md)"]
write("SUMMARY.md", "\n".join(SUMMARY))
# The navigation only: literate-nav reads it, no page is built from it.
mkdocs_gen_files.FilesEditor.current().files.get_file_from_path("SUMMARY.md").inclusion = \
    InclusionLevel.EXCLUDED
