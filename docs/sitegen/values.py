"""The numbers the hand-written pages quote, as ``{{ name }}`` values read off the code (so a
page cannot go stale when a constant changes)."""

from __future__ import annotations

import inspect


def values() -> dict[str, str]:
    import render_images

    from needlebench.leaderboard import stats
    from needlebench.leaderboard.verified import RETURN_TOLERANCE
    from needlebench.protocols.specs import PROTOCOLS
    from needlebench.protocols.watchdog import DEFAULT_ACT_TIMEOUT, GRACE_S
    from needlebench.tasks import dsa
    from needlebench.tasks.actions import N_ACTIONS, STATE_FIELDS
    from needlebench.tasks.needle_pick import NeedlePickEnv
    from needlebench.tasks.wrappers import H_CLUTCH
    from needlebench.untrusted import MAX_JSON_BYTES, MAX_JSON_DEPTH

    env = {k: p.default for k, p in inspect.signature(NeedlePickEnv).parameters.items()}
    pipeline = {k: p.default for k, p in inspect.signature(render_images.pipeline).parameters.items()}
    ci = inspect.signature(stats.bootstrap_ci).parameters["size"].default
    out = {
        "state.n": len(STATE_FIELDS),
        "actions.n": N_ACTIONS, "actions.last": N_ACTIONS - 1,
        "env.image_size": env["image_size"], "env.horizon": env["horizon"],
        "dsa.px": f"{dsa.OUT} × {dsa.OUT}", "dsa.shape": f"{dsa.OUT} × {dsa.OUT} × 3",
        "h_clutch": H_CLUTCH,
        "pipeline.seed": pipeline["seed"], "pipeline.steps": pipeline["steps"],
        "render.size": render_images.SIZE,
        "ci": f"{100 * ci:g} %",
        "json.mb": f"{MAX_JSON_BYTES / 1e6:g}", "json.depth": MAX_JSON_DEPTH,
        "return_tolerance": f"{RETURN_TOLERANCE:g}",
        "act_timeout": f"{DEFAULT_ACT_TIMEOUT:g}", "grace_s": f"{GRACE_S:g}",
    }
    for p in PROTOCOLS.values():
        out[f"protocol.{p.id}.train_steps"] = f"{p.train_steps:,}"
        out[f"protocol.{p.id}.episodes"] = f"{p.eval_episodes:,}"
        out[f"protocol.{p.id}.tasks"] = len(p.eval_tasks)
    return {k: str(v) for k, v in out.items()}
