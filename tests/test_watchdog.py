"""Outside code that does not return: an act past --act-timeout ends the command in one line
with exit 2 and no results file; Ctrl-C and SIGTERM end it though the agent swallows
KeyboardInterrupt. And no results file is ever written over another."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import needlebench
from needlebench.protocols import watchdog
from needlebench.protocols.specs import PROTOCOLS, Protocol

REPO = Path(__file__).resolve().parents[1]
HANG = textwrap.dedent("""
    import pathlib
    import time

    from needlebench.agents import Agent


    class Hang(Agent):
        name = "hang"
        supervision = "none"

        def act(self, obs):
            pathlib.Path(__file__).with_name("acting").touch()
            while True:  # a hanging act that swallows every interrupt
                try:
                    time.sleep(1000)
                except BaseException:
                    pass
""")


def _cli(tmp_path: Path, *args: str) -> subprocess.Popen:
    (tmp_path / "hangplug.py").write_text(HANG)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(tmp_path)])}
    return subprocess.Popen([sys.executable, "-m", "needlebench.cli", "run", "--agent",
                             "hangplug:Hang", "--protocol", "smoke", "--out",
                             str(tmp_path / "runs"), *args], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_hanging_act_ends_the_run_with_one_line_and_exit_2(tmp_path, workers):
    proc = _cli(tmp_path, "--act-timeout", "2", "--eval-workers", workers)
    _, err = proc.communicate(timeout=120)
    last = err.strip().splitlines()[-1]
    assert proc.returncode == 2 and "Traceback" not in err, err
    assert last.startswith("needlebench: agent 'hang': act did not return within 2 s"), last
    assert "episode seed" in last and "NeedlePick-Standard-v1" in last
    assert not list((tmp_path / "runs").glob("*.json"))


def _acting(tmp_path: Path, proc: subprocess.Popen) -> None:
    for _ in range(1200):  # until the act is running (polled, no time is asserted)
        if (tmp_path / "acting").exists() or proc.poll() is not None:
            return
        time.sleep(0.1)


def test_ctrl_c_ends_a_run_whose_act_swallows_keyboard_interrupt(tmp_path):
    proc = _cli(tmp_path, "--act-timeout", "0")
    _acting(tmp_path, proc)
    proc.send_signal(signal.SIGINT)  # swallowed by the act
    time.sleep(1)  # two signals, not one pending beside the other
    proc.send_signal(signal.SIGTERM)  # a second signal ends it at once
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == ("needlebench: stopped by a second SIGTERM; no "
                                            "results file written")
    assert not list((tmp_path / "runs").glob("*.json"))


def test_the_default_limit_is_for_outside_agents_only():
    from needlebench.agents.random import RandomAgent

    class Mine(RandomAgent):
        pass

    assert watchdog.limit_for(RandomAgent()) is None
    assert watchdog.limit_for(Mine()) == watchdog.DEFAULT_ACT_TIMEOUT
    with watchdog.act_limit(0):
        assert watchdog.limit_for(Mine()) is None
    with watchdog.act_limit(5):
        assert watchdog.limit_for(RandomAgent()) == 5.0
    with pytest.raises(ValueError, match="-1"):
        watchdog.set_limit(-1)


def test_a_results_file_is_never_written_over(tmp_path, monkeypatch):
    tiny = Protocol(id="test-watchdog-eval", note="test", train_steps=0, eval_every=0, eval_episodes=1,
                    eval_tasks=("NeedlePick-Standard-v0",))
    monkeypatch.setitem(PROTOCOLS, tiny.id, tiny)

    def evaluate():
        return needlebench.evaluate(lambda obs: 4, tiny.id, obs_mode="state", name="lift",
                                    supervision="none", out=tmp_path)

    first = evaluate()
    before = first.read_bytes()
    with pytest.raises(ValueError, match="already exists"):
        evaluate()
    assert first.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == [first.name]
