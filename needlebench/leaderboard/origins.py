"""A submission's ``agent.origin`` checked against the agents needlebench has, not taken as read.

A file naming a built-in agent must carry needlebench's origin (its distribution and that
agent's class as the entry), a preset of that agent and a config it has: on every field both
have, the preset's value with the file's overrides (fields added or removed since are let be).
Any other name is outside code and must carry an outside origin. ``submit`` refuses a file
without an origin; the board reads files from before origins were recorded only where they name
a built-in agent and pass its preset and config rules. An outside origin's distribution, version
and digest are checked against the installed code when the row is verified
(:mod:`~needlebench.agents.installed`).
"""

from __future__ import annotations

from typing import Any, Mapping

from ..agents.registry import AGENTS, resolve

FIRST_PARTY = "needlebench"  # the distribution of every built-in agent's origin


def _config_problem(name: str, agent: Mapping[str, Any]) -> str | None:
    """Why ``agent`` (a file's record) is no preset and config built-in agent ``name`` has."""
    spec, preset = AGENTS[name], agent["preset"]
    if preset not in (spec.presets or ("default",)):
        return (f"agent {name!r} has no preset {preset!r} (its presets: "
                f"{', '.join(spec.presets or ('default',))})")
    try:
        run = resolve(name, preset if spec.presets else None, agent.get("overrides") or None)
    except ValueError as exc:
        return str(exc)
    expected, config = run.config_dict(), agent["config"]
    if expected and not set(expected) & set(config):
        return f"agent.config is not a config of agent {name!r} (no field of its preset {preset!r})"
    differ = sorted(k for k in set(expected) & set(config) if expected[k] != config[k])
    if differ:
        return (f"agent.config is not agent {name!r}'s on preset {preset!r} with its overrides: "
                f"{', '.join(f'{k}={config[k]!r} (not {expected[k]!r})' for k in differ[:3])}")
    return None


def origin_problems(data: Mapping[str, Any], required: bool = True) -> list[str]:
    """Every way ``data``'s agent record contradicts its origin (see the module); a missing
    origin is a problem when ``required`` (``submit``) or for an agent that is not built in."""
    agent = data["agent"]
    name, origin = agent["name"], agent.get("origin")
    if name not in AGENTS:
        if origin is None:
            return [f"agent {name!r} is no built-in agent and its file records no origin (where "
                    "its code comes from)"]
        if origin.get("distribution") == FIRST_PARTY:
            return [f"agent {name!r} is no built-in agent, but its origin names {FIRST_PARTY}"]
        return []
    found = []
    if origin is None:
        if required:
            found.append(f"agent {name!r}: the file records no origin (results files from "
                         "before origins were recorded cannot be submitted; rerun or re-evaluate)")
    elif (origin.get("distribution"), origin.get("entry")) != (FIRST_PARTY, AGENTS[name].entry):
        found.append(f"agent {name!r} is a built-in agent, but its origin names "
                     f"{origin.get('entry')!r} of {origin.get('distribution')!r}, not "
                     f"{AGENTS[name].entry!r} of {FIRST_PARTY!r}")
    problem = _config_problem(name, agent)
    return found + ([problem] if problem else [])
