"""Plausible episodes: a results file's every episode must be one the task's FSM can produce."""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path

import gymnasium as gym
import pytest

from needlebench.agents import make_agent
from needlebench.agents.random import RandomAgent
from needlebench.cli import main
from needlebench.leaderboard import submissions as subs
from needlebench.protocols import results
from needlebench.protocols.plausible import episode_problem
from needlebench.protocols.runner import env_factory, evaluate
from needlebench.tasks import fsm
from needlebench.tasks.actions import X_PLUS

REPO = Path(__file__).resolve().parents[1]
SUBMITTED = next((REPO / "leaderboard" / "submissions").glob(
    "random--quick-train--NeedlePick-Standard-v0--s0--*.json"))
TASK = "NeedlePick-Standard-v0"


def ep(success: bool, ret: float, length: int, seed: int = 1) -> dict:
    return {"seed": seed, "success": success, "return": ret, "length": length}


def reachable(success: bool, length: int, guarded: int) -> float:
    final = 1.0 if success else -0.1
    return round(final - 0.001 * (length - 1 - guarded) - 0.01 * guarded, 6)


def test_the_rule_reads_the_fsm_table():
    assert fsm.HORIZON == 100
    assert [fsm.OUTCOMES[s].reward for s in fsm.FSMState] == [-0.001, -0.01, 1.0, -0.1]


@pytest.mark.parametrize("episode", [
    ep(False, -0.199, 100), ep(False, reachable(False, 100, 99), 100),
    ep(False, reachable(False, 100, 7), 100),  # out-of-workspace steps
    ep(True, 1.0, 1), ep(True, 0.901, 100),  # a success on the horizon's step earns +1
    ep(True, reachable(True, 30, 3), 30), ep(True, reachable(True, 100, 99), 100),
    ep(True, 0.961 + 4e-7, 40),  # within the runner's rounding to 6 decimals
])
def test_reachable_episodes_pass(episode):
    assert episode_problem(episode) is None


@pytest.mark.parametrize("episode, words", [
    (ep(True, -0.217, 100), "a success of length 100 returns 0.01 .. 0.901, not -0.217"),
    (ep(True, 0.0, 50), "a success of length 50"),
    (ep(False, 0.5, 100), "a failure of length 100 returns -1.09 .. -0.199, not 0.5"),
    (ep(False, -0.149, 50), "a failure of length 50: an episode that does not succeed times out"),
    (ep(False, -0.2175, 100), "return -0.2175 is not reachable by a failure of length 100"),
    (ep(True, 0.95, 40), "nearest 0.952"),  # 0.961 − 0.009·k misses 0.95
    (ep(True, 0.99, 1), "returns 1.0 .. 1.0, not 0.99"),  # a guarded success step is +1 only
    (ep(True, 0.801, 100), "not reachable"),  # ... as is a success on the horizon's step
    (ep(False, -0.209, 100), "not reachable"),  # a guarded step on the horizon's is -0.1 only
    (ep(True, 1.0, 2), "a success of length 2 returns 0.99 .. 0.999, not 1.0"),
    (ep(True, 0.5, 101), "episodes last 1 to 100 steps"),
])
def test_unreachable_episodes_are_named(episode, words):
    line = episode_problem(episode)
    assert line is not None and words in line, line


def test_the_horizon_is_the_task_s():
    assert episode_problem(ep(False, -0.1 - 0.001 * 49, 50), horizon=50) is None
    assert "length 100: episodes last 1 to 50" in episode_problem(ep(False, -0.199, 100), 50)


def _recount(data: dict) -> dict:
    for ev in data["evaluations"]:
        ev.update(results.evaluation(ev["step"], ev["task"], ev["episodes"]))
    data["summary"] = results.summary(data["evaluations"])
    return data


@pytest.fixture(scope="module")
def submitted() -> dict:
    data = json.loads(SUBMITTED.read_text())
    assert results.problems(data) == []
    return data


def all_success(data: dict) -> dict:
    """The attack of issue 24: every episode a success, returns and lengths kept."""
    data = copy.deepcopy(data)
    for ev in data["evaluations"]:
        for e in ev["episodes"]:
            e["success"] = True
    return _recount(data)


def one_success(data: dict) -> dict:
    """One episode turned into a success of a plausible-looking length and return."""
    data = copy.deepcopy(data)
    data["evaluations"][-1]["episodes"][0].update(success=True, length=40, **{"return": 0.95})
    return _recount(data)


def test_forgeries_are_refused(submitted):
    found = results.problems(all_success(submitted))
    assert len(found) == len(submitted["evaluations"])  # one line per evaluation
    assert found[0].startswith("evaluations[0] (step 2000, task NeedlePick-Standard-v0): "
                               "episode seed 1000000 is implausible: a success of length 100")
    assert found[0].endswith("(and 9 more episodes of this evaluation)")
    found = results.problems(one_success(submitted))
    last = len(submitted["evaluations"]) - 1
    assert found == [f"evaluations[{last}] (step 20000, task NeedlePick-Standard-v0): episode "
                     "seed 1000000 is implausible: return 0.95 is not reachable by a success of "
                     "length 40 (1 on its last step, -0.001 or -0.01 on each other; nearest "
                     "0.952)"]


def test_every_command_refuses_a_forgery_with_one_line(tmp_path, submitted, capsys):
    forged = tmp_path / "forged.json"
    forged.write_text(json.dumps(one_success(submitted)))
    where = "(step 20000, task NeedlePick-Standard-v0): episode seed 1000000 is implausible"
    assert main(["validate", str(forged)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 1 and out[0].startswith(f"{forged}: ") and where in out[0]

    d = tmp_path / "lb"
    assert main(["leaderboard", "submit", str(forged), "--dir", str(d)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"{forged}: rejected: ") and where in err[0]
    assert not (d / "submissions").exists() or not any((d / "submissions").iterdir())

    (d / "submissions").mkdir(parents=True, exist_ok=True)
    raw = forged.read_bytes()
    name = subs.canonical_name(json.loads(raw), hashlib.sha256(raw).hexdigest())
    (d / "submissions" / name).write_bytes(raw)  # dropped straight into the folder
    assert main(["leaderboard", "validate", "--dir", str(d)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 1 and out[0].startswith(f"{name}: ") and where in out[0]


class Pusher(RandomAgent):
    """Always x+: most of its steps are moves replaced by idle at the workspace's edge."""

    def act(self, obs) -> int:
        return X_PLUS


@pytest.mark.parametrize("agent", ["random", "scripted", "pusher"])
def test_real_episodes_are_plausible(agent):
    agent = Pusher(0) if agent == "pusher" else make_agent(agent, seed=0)
    env = env_factory(TASK, agent)()
    try:
        episodes = evaluate(agent, env, [11, 12])
    finally:
        env.close()
    assert [episode_problem(e) for e in episodes] == [None, None], episodes
    if isinstance(agent, Pusher):  # the guard fired, and the rule still holds
        assert all(e["return"] < reachable(False, 100, 10) for e in episodes)
    assert gym.spec(TASK).kwargs.get("horizon", fsm.HORIZON) == fsm.HORIZON
