"""The leaderboard's figures: deterministic SVG (fixed hash salt, no dates)."""

from __future__ import annotations

import io

import numpy as np

from ..protocols.specs import PROTOCOLS
from . import reported
from .cells import Groups, curves, eval_estimate, evaluation_of, groups
from .reported import MARKER
from .stats import iqm
from .submissions import Record, RowKey

EMA = 0.7  # learning curves: smoothed = EMA * previous + (1 - EMA) * current, as in the paper
SVG_SALT = "needlebench-leaderboard"


def ema(values: np.ndarray, factor: float = EMA) -> np.ndarray:
    """Exponential moving average: ``s[t] = factor * s[t-1] + (1 - factor) * x[t]``."""
    out = np.empty(len(values))
    for i, v in enumerate(values):
        out[i] = v if i == 0 else factor * out[i - 1] + (1 - factor) * v
    return out


def _label(key: RowKey, seeds: int, extra: str = "") -> str:
    """``agent (preset; overrides) [supervision]extra, N seeds``; names are plain (a leading
    "_" would hide it)."""
    text = (f"{key.agent} ({key.variant}) [{key.supervision}]{extra}, "
            f"{seeds} seed{'s' * (seeds > 1)}")
    return text.replace("$", r"\$")  # no mathtext from override values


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


def curve_figure(rows: Groups, protocol: str, task: str) -> bytes:
    """Learning curves: IQM across seeds (raw faint, EMA-smoothed bold), min-max seed band; on
    the authors' task, their own DreamerfD curve up to the protocol's length (dashed)."""
    fig, ax = _new_figure()
    authors = reported.curve_until(PROTOCOLS[protocol].train_steps)
    if task == reported.CURVE_TASK and authors:
        steps, rates = zip(*authors)
        ax.plot(steps, rates, color="black", linestyle="--", marker=".", linewidth=1,
                label=f"DreamerfD, the authors' curve, 1 seed {MARKER}")
    for i, (key, runs) in enumerate(rows.items()):
        steps, rates = curves(runs)
        colour = f"C{i % 10}"
        centre = np.array([iqm(rates[:, j]) for j in range(rates.shape[1])])
        ax.plot(steps, centre, color=colour, alpha=0.25, linewidth=1)
        ax.plot(steps, ema(centre), color=colour, linewidth=2, label=_label(key, len(runs)))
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
    tasks = PROTOCOLS[protocol].eval_tasks  # the paper's values are keyed by these
    rows = groups(records, protocol)
    fig, ax = _new_figure(8.0, 4.0)
    width = 0.8 / (len(rows) + 1)
    x = np.arange(len(tasks))
    for i, (key, runs) in enumerate(rows.items()):
        ests = [eval_estimate([evaluation_of(r, t) for r in runs])
                for t in PROTOCOLS[protocol].tasks_for(key.task)]
        value = np.array([e.value for e in ests])
        err = np.array([[e.value - e.low, e.high - e.value] for e in ests]).T
        ax.bar(x + i * width, value, width, yerr=err, capsize=2, color=f"C{i % 10}",
               label=_label(key, len(runs), f" ← {key.task}"))
    known = [j for j, t in enumerate(tasks) if t in paper]
    ax.bar(x[known] + len(rows) * width, [paper[tasks[j]] for j in known], width,
           color="white", edgecolor="grey", hatch="//", label=f"DreamerfD {MARKER}")
    tilt = {"rotation": 25, "ha": "right", "rotation_mode": "anchor"} if len(tasks) > 6 else {}
    ax.set_xticks(x + width * len(rows) / 2, labels, **tilt)
    ax.set(title=protocol, ylabel="success rate", ylim=(0, 1.05))
    ax.grid(axis="y", alpha=0.3)
    if len(tasks) > 6:  # long rows of labels: tilted, the legend below them
        fig.legend(loc="outside lower center", fontsize=8, ncol=2)
    else:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=8, ncol=2)
    return _svg(fig)
