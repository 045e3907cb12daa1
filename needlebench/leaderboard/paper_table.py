"""The paper's results beside needlebench's: ``paper.md``, generated with the leaderboard.

Every paper figure comes from :mod:`.reported` (the one place they live), every needlebench
figure from the submissions of :data:`TASK` at :data:`PRESET` (the agents' own rows, no
overrides), aggregated as the leaderboard aggregates them (:mod:`.cells`), each with its seeds,
interval, replay status and the command that reproduces it. A cell with no submission says
so. :data:`LEVELS` are the levels the paper reaches, each reported as met or not.
"""

from __future__ import annotations

from ..agents.dreamer.config import PRESETS
from ..protocols.specs import PROTOCOLS, ROBUSTNESS_TASKS, TRANSFER_TASKS
from ..tasks.registry import version_of, versioned
from . import reported
from .cells import Estimate, eval_estimate, evaluation_of, replay_cell
from .submissions import Record

TASK = "NeedlePick-Standard-v1"
VERSION = version_of(TASK)  # the version of every task a needlebench cell evaluates
PRESET = "cpu-authors"  # the networks of every needlebench cell (the CPU's; see SETTING)
CURVE_AT = 20_000  # the curve's mark compared with the paper's converged figure
#: (what, the level): the paper's converged success reached within CURVE_AT steps, a success
#: on every transfer needle, and the drop from η = 0 to η = 0.5 the paper reports.
LEVELS = {"curve": reported.TRAIN[0][2], "needle": 0.60, "noise50": reported.NOISE50_DROP}
RUN = "--threads 1 --checkpoint-every 250"


def _k(steps: int) -> str:
    return f"{steps // 1000}k"


def _runs(records: list[Record], agent: str, protocol: str, stopped: bool = False
          ) -> list[Record]:
    """The row's runs by seed: ``agent`` on :data:`TASK` at :data:`PRESET`, no overrides;
    a training protocol's runs stopped early only with ``stopped`` (the longest per seed)."""
    out: dict[int, Record] = {}
    for r in sorted(records, key=lambda r: (r.seed, r.data.get("stopped_at", 0))):
        d, a = r.data, r.data["agent"]
        if (d["protocol"], d["task"]["id"], a["name"], a["preset"]) != (protocol, TASK, agent,
                                                                        PRESET):
            continue
        if a.get("overrides") or (("stopped_at" in d) and not stopped):
            continue
        out[r.seed] = r
    return [out[s] for s in sorted(out)]


def _mark(run: Record, step: int) -> dict | None:
    """``run``'s evaluation at ``step``; None where it stopped before it."""
    return next((e for e in run.data["evaluations"] if e["step"] == step), None)


def _seeds(runs: list[Record]) -> str:
    return " ".join(str(r.seed) for r in runs)


def _train_command(agent: str, protocol: str, runs: list[Record], carry: bool = False) -> str:
    """The runs' command; ``carry``: each carried on from its paper-early folder to CURVE_AT."""
    seeds = _seeds(runs) or "0"
    frm = (f"--from runs/dreamerfd-{TASK}-paper-early-s$s --until {CURVE_AT} " if carry else "")
    return (f"`for s in {seeds}; do needlebench run --agent {agent} --preset {PRESET} "
            f"--protocol {protocol} --task {TASK} --seed $s {frm}{RUN}; done`"
            + (" (after paper-early)" if carry else ""))


def _eval_command(protocol: str, runs: list[Record]) -> str:
    seeds = _seeds(runs) or "0"
    return (f"`for s in {seeds}; do needlebench eval --checkpoint runs/dreamerfd-{TASK}-"
            f"paper-early-s$s/checkpoint --protocol {protocol} --workers 2; done` (after "
            "paper-early)")


def _cell(est: Estimate | None, runs: list[Record], note: str = "") -> str:
    if est is None or not runs:
        return "no submission yet"
    return f"{est.text()}{note}; {replay_cell(runs).text}"


def _met(ok: bool | None, text: str) -> str:
    return "not yet measured" if ok is None else f"{'met' if ok else 'not met'}: {text}"


def _estimate_at(step: int, runs: list[Record]) -> Estimate | None:
    """The runs' estimate at the mark ``step`` (each of them reached it); None without runs."""
    return eval_estimate([_mark(r, step) for r in runs]) if runs else None


def _reached(step: int, *groups: list[Record]) -> list[Record]:
    """Every seed's run that reached ``step``, from the first of ``groups`` holding one (a
    paper-train run carried on from paper-early repeats its marks: one seed counts once)."""
    out: dict[int, Record] = {}
    for group in groups:
        for r in group:
            if r.seed not in out and _mark(r, step):
                out[r.seed] = r
    return [out[s] for s in sorted(out)]


def _training_rows(records: list[Record]) -> list[list[str]]:
    early = _runs(records, "dreamerfd", "paper-early", stopped=True)
    train = _runs(records, "dreamerfd", "paper-train", stopped=True)
    end = PROTOCOLS["paper-early"].train_steps
    furthest = max((e["step"] for r in train for e in r.data["evaluations"]), default=0)
    carried = _reached(furthest, train)  # the seeds on their way to a mark not yet reached
    rows = []
    for step, value in reported.curve_until(CURVE_AT):  # every seed that reached the mark
        at = _reached(step, early, train)
        est = _estimate_at(step, at)
        rows.append([f"DreamerfD, standard needle, {_k(step)} steps (the authors' curve)",
                     f"{value:.2f}", _cell(est, at), "—",
                     _train_command("dreamerfd", "paper-early", at) if step <= end
                     else _train_command("dreamerfd", "paper-train", at or carried, carry=True)])
    at = _reached(CURVE_AT, train)
    est = _estimate_at(CURVE_AT, at)
    goal = LEVELS["curve"]
    level = (_met(est.value >= goal, f"{est.value:.2f} against {goal:.2f}") if est else
             f"not yet measured: the curve has reached {_k(furthest)}" if furthest else
             _met(None, ""))
    rows.append([f"DreamerfD, standard needle, converged ({_k(reported.CONVERGED_AT)} of "
                 f"{_k(PROTOCOLS['paper-train'].train_steps)} steps); needlebench at "
                 f"{_k(CURVE_AT)}", reported.TRAIN[0][1], _cell(est, at), level,
                 _train_command("dreamerfd", "paper-train", at or carried, carry=True)])
    return rows


def _eval_rows(records: list[Record]) -> list[list[str]]:
    rows = []
    transfer = _runs(records, "dreamerfd", "paper-transfer")
    for task in TRANSFER_TASKS:
        mine = versioned(task, VERSION)
        est = eval_estimate([evaluation_of(r, mine) for r in transfer]) if transfer else None
        goal = LEVELS["needle"]
        rows.append([f"DreamerfD, transfer to {mine.split('-')[1]} (100 episodes)",
                     f"{reported.TRANSFER[task]:.2f}", _cell(est, transfer),
                     _met(None if est is None else est.value >= goal,
                          f"{est.value:.2f} against {goal:.2f}" if est else ""),
                     _eval_command("paper-transfer", transfer)])
    robust = _runs(records, "dreamerfd", "paper-robustness")
    ests = {t: eval_estimate([evaluation_of(r, versioned(t, VERSION)) for r in robust])
            for t in ROBUSTNESS_TASKS} if robust else {}
    labels = ("η = 0", "η = 0.1", "η = 0.5")
    for task, label in zip(ROBUSTNESS_TASKS, labels):
        paper = reported.ROBUSTNESS.get(task)
        paper_text = (f"{paper:.2f}" if paper is not None
                      else f"{reported.NOISE50_DROP:.2f} below η = 0 (reported as a drop)")
        level = "—"
        if task == ROBUSTNESS_TASKS[-1]:
            drop = ests[ROBUSTNESS_TASKS[0]].value - ests[task].value if ests else None
            level = _met(None if drop is None else drop <= LEVELS["noise50"],
                         f"{drop:.2f} below η = 0, against at most {LEVELS['noise50']:.2f}"
                         if drop is not None else "")
        rows.append([f"DreamerfD, depth noise {label} (100 episodes)", paper_text,
                     _cell(ests.get(task), robust), level,
                     _eval_command("paper-robustness", robust)])
    return rows


def _comparison_rows(records: list[Record]) -> list[list[str]]:
    early = _runs(records, "dreamerfd", "paper-early", stopped=True)
    end = PROTOCOLS["paper-early"].train_steps
    rows = []
    variants = [*reported.ABLATIONS.items(), ("dreamerv2", "DreamerV2")]
    for agent, label in variants:
        runs, at = _runs(records, agent, "paper-early"), end
        if not runs:  # none has finished: the runs on their way, at the mark all of them reached
            runs = _runs(records, agent, "paper-early", stopped=True)
            at = min((r.data["evaluations"][-1]["step"] for r in runs), default=end)
        est, ref = _estimate_at(at, runs), _estimate_at(at, _reached(at, early))
        paper = reported.ABLATION_RESULT if agent in reported.ABLATIONS else reported.TRAIN[1][1]
        cell = _cell(est, runs, f", stopped at {_k(at)} of {_k(end)}" if at < end else "")
        level = "—"
        if agent in reported.ABLATIONS and (est is None or ref is None):
            level = _met(None, "")
        elif agent in reported.ABLATIONS:
            versus = f"{est.value:.2f} against DreamerfD's {ref.value:.2f}"
            level = (f"not yet measured: at {_k(at)}, {versus} at {_k(at)}" if at < end
                     else _met(est.value < ref.value, versus))
        rows.append([f"{label} (`{agent}`), {_k(end)} steps", paper, cell, level,
                     _train_command(agent, "paper-early", runs)])
    return rows


def setting() -> list[str]:
    """How needlebench's cells differ from the authors' setting, from the configs."""
    paper, mine = PRESETS["paper"].to_dict(), PRESETS[PRESET].to_dict()
    diff = ", ".join(f"{k} {paper[k]} → {mine[k]}" for k in paper
                     if paper[k] != mine[k] and k != "preset")
    early = PROTOCOLS["paper-early"]
    return [f"- Networks and batch: the `{PRESET}` preset against the paper's (`paper`): {diff}. "
            "The schedule is the authors' (100 train calls every 50 steps, their two "
            "world-model and two actor-critic steps a call).",
            f"- Steps: `paper-early` is the first {early.train_steps:,} of the paper's "
            f"{PROTOCOLS['paper-train'].train_steps:,} (the same marks, {early.eval_episodes} "
            f"evaluation episodes each, {early.demo_steps:,} demonstration steps); the curve "
            "row carries one seed on under `paper-train`.",
            f"- The scene: `{TASK}`, needlebench's camera on the authors' view of the gripper "
            "(v1); the authors' own simulator is not used.",
            "- Transfer and robustness evaluate each seed's final `paper-early` checkpoint "
            f"({_k(early.train_steps)} steps), the paper its converged policy "
            f"({_k(PROTOCOLS['paper-train'].train_steps)})."]


def _table(rows: list[list[str]]) -> list[str]:
    head = ["the paper's result", "the paper", f"needlebench (`{PRESET}`, {TASK})",
            "the level", "command"]
    return [f"| {' | '.join(head)} |", "|" + "---|" * len(head),
            *(f"| {' | '.join(c.replace('|', '/') for c in row)} |" for row in rows)]


def markdown(records: list[Record]) -> str:
    """The page: the three tables and how the setting differs."""
    return "\n".join([
        "# The paper's table, on needlebench", "",
        "Generated by `needlebench leaderboard build` from `leaderboard/submissions` and "
        "`needlebench/leaderboard/reported.py`; never typed. Cells: the IQM across seeds "
        "with a 95% stratified-bootstrap interval (one seed: a 95% Wilson interval over its "
        "episodes), as on the leaderboard; each names its seeds' count and replay status.", "",
        "## Learning (standard needle)", "", *_table(_training_rows(records)), "",
        "## Transfer and robustness", "", *_table(_eval_rows(records)), "",
        "## Ablations and DreamerV2", "", *_table(_comparison_rows(records)), "",
        "## What differs from the authors' setting", "", *setting(), ""])
