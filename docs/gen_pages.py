"""Generate the site's pages at build time (``mkdocs-gen-files`` runs this on every build).

From the code and the committed data, never typed by hand:

- ``tasks/<needle>.md``: one page per needle family, from ``needlebench.tasks.registry.TASKS``,
  the needle tables in the ``needles`` / ``heldout`` docstrings, the env's spaces and the
  ``NeedlePickEnv`` docstring (rewards, arguments, version history); images from
  ``docs/render_images.py``;
- ``agents/<name>.md``: one page per agent of ``needlebench.agents.registry.AGENTS`` (its
  declaration's description, presets, settable keys, supervision) with its leaderboard rows
  (``leaderboard/submissions``, through ``needlebench.leaderboard.tables``) and the command
  that reproduces each;
- ``leaderboard/index.md``: the leaderboard page itself (``needlebench.leaderboard.pages``), and
  ``leaderboard/paper.md``, the paper's table beside needlebench's (``.paper_table``);
- the ``<!-- gen:NAME -->`` markers of the hand-written pages (protocols table, results
  schema, ...), and ``SUMMARY.md`` (the navigation).
"""

from __future__ import annotations

import inspect
import io
import json
import re
import tokenize
from pathlib import Path

import mkdocs_gen_files

import needlebench  # noqa: F401  (registers the tasks)
from needlebench.agents import registry
from needlebench.agents.base import SUPERVISION
from needlebench.leaderboard import pages
from needlebench.leaderboard.cells import REFERENCE, eval_estimate, groups
from needlebench.leaderboard.submissions import load_submissions
from needlebench.leaderboard.tables import Table, eval_table, markdown, training_table
from needlebench.protocols.names import run_name
from needlebench.protocols.specs import PROTOCOLS
from needlebench.tasks import heldout, needles
from needlebench.tasks.actions import STATE_FIELDS
from needlebench.tasks.registry import TASKS, version_of

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
BOARD = ROOT / "leaderboard"
records, invalid = load_submissions(BOARD)
if invalid:
    raise SystemExit("invalid leaderboard submissions:\n"
                     + "\n".join(f"{f}: {p}" for f, p in invalid))


def write(path: str, text: str) -> None:
    with mkdocs_gen_files.open(path, "w") as f:
        f.write(text.rstrip() + "\n")


def rst(text: str) -> str:
    """A docstring's reST/Sphinx markup as Markdown: roles and ````literals```` become code
    (as ``docs/griffe_rst.py`` does for the API reference)."""
    text = re.sub(r":(?:py:)?\w+:`(~?)([^`]+)`",
                  lambda m: f"`{m.group(2).split('.')[-1] if m.group(1) else m.group(2)}`", text)
    return re.sub(r"``(.+?)``", r"`\1`", text)


def doc_sections(obj) -> dict[str, str]:
    """A docstring's ``## Title`` sections, as Markdown."""
    out, title = {}, ""
    for line in inspect.getdoc(obj).splitlines():
        if line.startswith("## "):
            title = line[3:].strip()
            out[title] = ""
        elif title:
            out[title] += line + "\n"
    return {k: rst(v).strip() for k, v in out.items()}


def rst_table(doc: str) -> dict[str, str]:
    """name -> description of the reST simple table in a docstring (first column: the name;
    further columns after the second are added as ``header value``)."""
    lines = doc.splitlines()
    borders = [i for i, line in enumerate(lines) if line.strip() and set(line) <= {"=", " "}]
    if len(borders) < 2:
        return {}
    spans = [(m.start(), m.end()) for m in re.finditer(r"=+", lines[borders[0]])]
    starts = [a for a, _ in spans] + [10_000]
    header = None
    first, last = borders[0] + 1, borders[-1]
    if len(borders) == 3:
        header = [lines[first][a:b].strip() for a, b in zip(starts, starts[1:])]
        first = borders[1] + 1
    rows: dict[str, list[str]] = {}
    name = None
    for line in lines[first:last]:
        parts = [line[a:b].strip() for a, b in zip(starts, starts[1:])]
        if parts[0]:
            name = parts[0]
            rows[name] = parts[1:]
        elif name:
            rows[name] = [f"{old} {new}".strip() for old, new in zip(rows[name], parts[1:])]
    out = {}
    for name, parts in rows.items():
        extra = [f"{header[i + 1]} {p} mm" for i, p in enumerate(parts[1:], 1) if p] \
            if header else []
        out[name] = parts[0] + (f" ({', '.join(extra)})" if extra else "")
    return out


def cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def md_table(headers: list[str], rows: list[list]) -> str:
    lines = [f"| {' | '.join(headers)} |", "|" + "---|" * len(headers)]
    lines += [f"| {' | '.join(cell(c) for c in row)} |" for row in rows]
    return "\n".join(lines)


def code(value) -> str:
    return f"`{value!r}`" if not isinstance(value, str) else f'`"{value}"`'


# ---- tasks ---------------------------------------------------------------------------------

ENV = __import__("needlebench.tasks.needle_pick", fromlist=["NeedlePickEnv"]).NeedlePickEnv
ENV_DOC = doc_sections(ENV)
NEEDLE_TEXT = {**rst_table(needles.__doc__), **rst_table(heldout.__doc__)}
NEEDLE_TEXT["random"] = ("a new procedural needle every episode, drawn uniformly from "
                         + "; ".join(f"{k} {v}" for k, v in needles.RANDOM_RANGES.items())
                         + " (`needles.RANDOM_RANGES`)")
FAMILIES: dict[str, list[str]] = {}
for task_id, kwargs in TASKS.items():
    FAMILIES.setdefault(kwargs["needle"], []).append(task_id)


def space_text(obs_mode: str) -> str:
    """The observation space at ``image_size=600``, without Box bounds arrays."""
    from gymnasium import spaces

    from needlebench.tasks.arguments import observation_space

    def text(space) -> str:
        if isinstance(space, spaces.Dict):
            return "Dict(" + ", ".join(f"{k}: {text(v)}" for k, v in space.spaces.items()) + ")"
        if isinstance(space, spaces.Box) and (space.low.min() != space.low.max()
                                              or space.high.min() != space.high.max()):
            return f"Box({space.shape}, {space.dtype})"
        return str(space)

    return f"`{text(observation_space(obs_mode, 600))}`"


def family_title(needle: str) -> str:
    return needle.replace("heldout-", "held-out ").capitalize()


def task_page(needle: str, ids: list[str]) -> str:
    main = next(t for t in reversed(ids)  # the newest version's noise-free id
                if not t.startswith("NeedlePick-v") and not TASKS[t].get("depth_noise"))
    rows = [[f"`{t}`", code(TASKS[t]["needle"]), TASKS[t].get("depth_noise", 0.0)] for t in ids]
    spaces = [[f"`{m}`", space_text(m)] for m in ("state", "rgbd", "dsa", "mixed")]
    held = needle.startswith("heldout-")
    lines = [
        f"# {family_title(needle)} needle", "",
        f"**Needle** (`needle={needle!r}`): {NEEDLE_TEXT.get(needle, '(no description)')}.", "",
        ("Held out: no training task and no `random` draw produces this family; it is one of "
         "the `family-transfer` protocol's evaluation tasks." if held else ""), "",
        "## Task ids", "", md_table(["id", "needle", "depth noise η"], rows), "",
        "```python",
        "import gymnasium as gym",
        "import needlebench  # registers the ids",
        "",
        f'env = gym.make("{main}", obs_mode="dsa", horizon=100)',
        f'env = gym.make("NeedlePick-v1", needle="{needle}", depth_noise=0.1)  # the same needle',
        "```", "",
        "## Pictures", "",
        f"The scripted demonstrator's episode on `{main}`, seed 0, four key frames "
        "(`python docs/render_images.py`; the same as "
        f"`needlebench render --task {main} --obs-mode dsa --size 160 --out X.png`).", "",
        f"![camera]({'../images/tasks/'}{needle}-camera.png)", "",
        f"![RGB, depth and the three DSA channels]({'../images/tasks/'}{needle}-dsa.png)", "",
        "## Spaces", "",
        f"**Actions**: {ENV_DOC['Action Space']}", "",
        md_table(["obs_mode", "observation space (image_size 600)"], spaces), "",
        ENV_DOC["Observation Space"], "",
        "## Rewards and episode end", "", ENV_DOC["Rewards"], "", ENV_DOC["Episode End"], "",
        "## Version history", "", ENV_DOC["Version History"], "",
    ]
    return "\n".join(lines)


def tasks_index() -> str:
    rows = [[f"[{family_title(n)}]({n}.md)", ", ".join(f"`{t}`" for t in ids),
             NEEDLE_TEXT.get(n, "")] for n, ids in FAMILIES.items()]
    return md_table(["needle family", "ids", "needle"], rows)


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
    lines += ["## Run it", "", "```bash",
              f"needlebench run --agent {name} --protocol smoke",
              f"needlebench run --agent {name} --protocol quick-train --seed 0"
              + (" --preset " + spec.presets[-1] + "  # another preset" if spec.presets else ""),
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


# ---- protocols and results -----------------------------------------------------------------


def protocols_table() -> str:
    rows = []
    for p in PROTOCOLS.values():
        rows.append([f"`{p.id}`", p.description, f"{p.train_steps:,}" if p.trains else "—",
                     f"{p.eval_every:,}" if p.trains else "—", p.eval_episodes,
                     f"{p.demo_steps:,}" if p.demo_steps else "—",
                     ", ".join(f"`{t.removesuffix('-v0')}`" for t in p.eval_tasks)
                     + " (in the training task's version)" if p.eval_tasks
                     else "the training task",
                     f"`{p.preset}`" if p.preset else "—"])
    return md_table(["protocol", "what", "train steps", "evaluate every", "episodes",
                     "demo steps", "evaluated on", "preset"], rows)


def schema_text() -> str:
    schema = json.loads((ROOT / "needlebench/protocols/results.schema.json").read_text())

    def walk(node: dict, path: str, required: bool, rows: list) -> None:
        kind = node.get("type", "")
        kind = "/".join(kind) if isinstance(kind, list) else kind
        if "enum" in node:
            kind += " of " + ", ".join(f"`{v}`" for v in node["enum"])
        if "const" in node:
            kind += f" = `{node['const']}`"
        if path:
            rows.append([f"`{path}`", kind, "yes" if required else "", node.get("description", "")])
        for key, child in node.get("properties", {}).items():
            walk(child, f"{path}.{key}" if path else key, key in node.get("required", []), rows)
        items = node.get("items")
        if isinstance(items, dict):
            walk(items, f"{path}[]", True, rows)

    rows: list = []
    walk(schema, "", True, rows)
    defs = schema.get("$defs") or schema.get("definitions") or {}
    for name, node in defs.items():
        walk(node, f"$defs.{name}", True, rows)
    return (md_table(["field", "type", "required", "description"], rows)
            + "\n\n??? note \"The schema itself\"\n\n    ```json\n"
            + "\n".join("    " + line for line in json.dumps(schema, indent=2).splitlines())
            + "\n    ```")


# ---- write everything ----------------------------------------------------------------------

for needle, ids in FAMILIES.items():
    if not (DOCS / "images/tasks" / f"{needle}-dsa.png").is_file():
        raise SystemExit(f"no images of needle {needle!r}: run python docs/render_images.py")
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
with mkdocs_gen_files.open("leaderboard/screenshot.png", "wb") as f:
    f.write((BOARD / "screenshot.png").read_bytes())

MARKERS = {
    "tasks-table": tasks_index,
    "env-arguments": lambda: ENV_DOC["Arguments"],
    "env-starting-state": lambda: ENV_DOC["Starting State"],
    "dsa-doc": lambda: rst(inspect.getdoc(__import__("needlebench.tasks.dsa",
                                                     fromlist=["x"]))),
    "clutch-doc": lambda: rst(inspect.getdoc(__import__("needlebench.tasks.wrappers",
                                                        fromlist=["x"]).VirtualClutch)),
    "agents-table": agents_index,
    "protocols-table": protocols_table,
    "results-schema": schema_text,
    "leaderboard-legend": lambda: pages.LEGEND,
    "state-fields": lambda: md_table(["index", "field", "low", "high"], [
        [str(i), f"`{name}`", str(low), str(high)]
        for i, (name, (low, high)) in enumerate(STATE_FIELDS.items())]),
    "supervision-table": lambda: md_table(["supervision", "what the row learns from"],
                                          [[f"`{k}`", v] for k, v in SUPERVISION.items()]),
}
for page in sorted(DOCS.rglob("*.md")):
    text = page.read_text()
    if "<!-- gen:" not in text:
        continue

    def fill(m: re.Match) -> str:
        return MARKERS[m.group(1)]()

    rel = page.relative_to(DOCS).as_posix()
    write(rel, re.sub(r"<!-- gen:([\w-]+) -->", fill, text))

SUMMARY = ["* [Home](index.md)",
           "* Tasks", "    * [Overview](tasks/index.md)",
           *[f"    * [{family_title(n)}](tasks/{n}.md)" for n in FAMILIES],
           "    * [v1 against v0 and the authors' scene](fidelity.md)",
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
           "    * [The cloners](cloning.md)", "    * [Verification](verification.md)"]
write("SUMMARY.md", "\n".join(SUMMARY))
