"""The speed page's tables, from the benchmarks' JSON files in ``docs/data/speed/`` (each
written by ``python benchmarks/NAME.py ... --json docs/data/speed/NAME.json``)."""

from __future__ import annotations

import json
from pathlib import Path

from .markdown import md_table


def _load(folder: Path, name: str) -> dict:
    return json.loads((Path(folder) / f"{name}.json").read_text())


def caption(d: dict) -> str:
    """The command, the machine and how busy other processes kept it meanwhile."""
    m = d["machine"]
    load = m.get("other_processes_cores")
    busy = f"; other processes kept {load:g} of its {m['cores']} cores busy meanwhile" \
        if load is not None else ""
    return f"`{d['command']}` on {m['cpu']} ({m['cores']} cores, Python {m['python']}{busy})."


def env_table(d: dict) -> str:
    r = d["results"]
    versions = r["versions"]
    cases = list(dict.fromkeys(row["case"] for row in r["rows"]))
    at = {(row["case"], row["version"]): row for row in r["rows"]}
    rows = []
    for case in cases:
        cells = [f"{at[case, v]['steps_per_s']:.0f}" for v in versions]
        cells += [f"{at[case, v]['reset_ms']:.1f}" for v in versions]
        if len(versions) > 1:
            new, old = (at[case, v]["steps_per_s"] for v in (versions[-1], versions[0]))
            cells.append(f"{new / old:.2f}")
        rows.append([case, at[case, versions[-1]]["steps"], *cells])
    head = ["obs_mode", "steps timed", *[f"steps/s v{v}" for v in versions],
            *[f"reset ms v{v}" for v in versions]]
    head += [f"v{versions[-1]} / v{versions[0]}"] if len(versions) > 1 else []
    sps = {case: at[case, versions[-1]]["steps_per_s"] for case in cases}
    ratio = (f"On v{versions[-1]}, `state` steps {sps['state'] / sps['rgbd 600x600']:.0f} times "
             "as fast as `rgbd` at 600 × 600, and DSA's fast path "
             f"{sps['dsa'] / sps['dsa exact']:.1f} times as fast as its exact one.")
    return f"{md_table(head, rows)}\n\n{ratio} {caption(d)}"


def demo_table(d: dict) -> str:
    rows = [[f"`{r['task']}`", f"{r['successes']} / {r['episodes']}", f"{r['median_steps']:g}",
             r["max_steps"]] for r in d["results"]["rows"]]
    return md_table(["task", "successes", "median steps (successes)", "longest success"],
                    rows) + f"\n\n{caption(d)}"


def dreamer_table(d: dict) -> str:
    r = d["results"]
    rows = [[f"`{row['preset']}`", row["updates"], f"{row['updates_per_s']:.2f}",
             f"{row['act_ms']:.1f}"] for row in r["rows"]]
    return md_table(["preset", "updates timed", "updates/s", "policy step ms"], rows) + \
        f"\n\nDevice {r['device']}, torch {r['torch']}, {r['threads']} torch thread(s). {caption(d)}"


def cloning_table(ds: list[dict]) -> str:
    rows = []
    for d in ds:
        r = d["results"]
        name = r["agent"] + "".join(f" `{k}={v}`" for k, v in r["overrides"].items())
        rows.append([name, f"`{r['preset']}`", f"{r['update_ms']:.1f} ({r['batch']})",
                     f"{r['act_ms']:.2f}", f"{r['collection_ms']:.2f}", f"{r['reset_ms']:.1f}",
                     f"{r['env_step_ms']:.2f}", f"{r['label_ms']:.2f}"])
    return md_table(["agent", "preset", "update ms (batch)", "policy step ms",
                     "labelled collection ms a step", "reset ms", "env step ms", "label ms"],
                    rows) + "\n\n" + " ".join(caption(d) for d in ds)


def eval_table(d: dict) -> str:
    r = d["results"]
    n = r["workers"]
    rows = [[row["agent"], row["episodes"], f"{row['one_per_s']:.2f}",
             f"{row['workers_per_s']:.2f}", f"{row['workers_per_s'] / row['one_per_s']:.2f}",
             "yes" if row["files_agree"] else "no",
             ", ".join(f"{v:g}" for v in row["other_processes_cores"].values())]
            for row in r["rows"]]
    return md_table(["agent", "episodes", "1 process: episodes/s", f"{n} workers: episodes/s",
                     "ratio", "files agree", "other processes' cores (1, then N)"], rows) + \
        f"\n\n`{r['protocol']}`. {caption(d)}"


def markers(folder: Path) -> dict:
    return {
        "speed-env": lambda: env_table(_load(folder, "env_speed")),
        "speed-demo": lambda: demo_table(_load(folder, "demo_success")),
        "speed-dreamer": lambda: dreamer_table(_load(folder, "dreamer_speed")),
        "speed-cloning": lambda: cloning_table([_load(folder, p.stem) for p in
                                                sorted(Path(folder).glob("cloning_speed*.json"))]),
        "speed-eval": lambda: eval_table(_load(folder, "eval_speed")),
    }
