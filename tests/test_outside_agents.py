"""Bring your own agent: the example plugin (``examples/needlebench-reinforce``) found by
``module:Class`` and by its entry point, run, re-evaluated, validated, submitted and replayed;
a callable evaluated; every way outside code goes wrong refused in one line."""

import json
import shutil
import textwrap
from pathlib import Path

import pytest

import needlebench
from needlebench.agents.registry import lookup
from needlebench.cli import main
from needlebench.leaderboard import submissions as subs
from needlebench.leaderboard.pages import render
from needlebench.protocols import results
from needlebench.protocols.marks import SaveAtMarks
from needlebench.protocols.specs import PROTOCOLS, Protocol

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "needlebench-reinforce"
ENTRY = "needlebench_reinforce.agent:Reinforce"
TRANSFER = Protocol(id="test-outside-transfer", note="test", train_steps=0, eval_every=0, eval_episodes=2,
                    eval_tasks=("NeedlePick-Standard-v0", "NeedlePick-Small-v0"))
TINY = Protocol(id="test-outside", note="test-sized", train_steps=20, eval_every=10, eval_episodes=1)


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """The example package as if pip-installed: its code and a ``*.dist-info`` with its entry
    point on ``sys.path`` (a copy, so a test may change its source)."""
    site = tmp_path / "site"
    shutil.copytree(EXAMPLE / "needlebench_reinforce", site / "needlebench_reinforce")
    info = site / "needlebench_reinforce-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: needlebench-reinforce\n"
                                   "Version: 0.1.0\n")
    (info / "top_level.txt").write_text("needlebench_reinforce\n")
    (info / "entry_points.txt").write_text(f"[needlebench.agents]\nreinforce = {ENTRY}\n")
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setitem(PROTOCOLS, TRANSFER.id, TRANSFER)
    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)
    yield site
    import sys

    for name in [m for m in sys.modules if m.startswith("needlebench_reinforce")]:
        del sys.modules[name]


def _one_line(capsys, code, *words):
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err and err[-1].startswith("needlebench"), err
    assert sum("needlebench" in line and ":" in line for line in err[-1:]) == 1
    assert "Traceback" not in "\n".join(err)
    for word in words:
        assert word in err[-1], err[-1]
    return err[-1]


def test_the_example_plugin_runs_evaluates_submits_and_replays(plugin, tmp_path, capsys):
    out = tmp_path / "runs"
    # by module:Class and by its entry-point name: the same agent, the same row name
    assert main(["run", "--agent", ENTRY, "--protocol", "smoke", "--out", str(out / "a")]) == 0
    assert main(["run", "--agent", "reinforce", "--protocol", "smoke", "--out", str(out)]) == 0
    [file] = out.glob("*.json")
    data = results.load(file)
    assert results.problems(data) == []
    origin = data["agent"]["origin"]
    assert (data["agent"]["name"], data["agent"]["supervision"]) == ("reinforce", "reward")
    assert (origin["entry"], origin["distribution"], origin["version"]) == \
        (ENTRY, "needlebench-reinforce", "0.1.0")
    assert len(origin["source_sha256"]) == 64
    assert results.load(next((out / "a").glob("*.json")))["agent"]["origin"] == origin
    ckpt = file.with_suffix("") / "checkpoint"

    # re-evaluated from its checkpoint: the run record names outside code, so --agent names it
    assert main(["eval", "--checkpoint", str(ckpt), "--protocol", TRANSFER.id,
                 "--out", str(tmp_path / "evals")]) == 2
    _one_line(capsys, 2, "outside agent", "--trust-code")
    assert main(["eval", "--checkpoint", str(ckpt), "--agent", "reinforce",
                 "--protocol", TRANSFER.id, "--out", str(tmp_path / "evals")]) == 0
    [evaluated] = (tmp_path / "evals").glob("*.json")
    assert results.problems(results.load(evaluated)) == []

    # submitted to a copy of the leaderboard: its row names its distribution
    board = tmp_path / "lb"
    shutil.copytree(Path(__file__).resolve().parents[1] / "leaderboard", board)
    assert main(["leaderboard", "submit", str(file), "--dir", str(board)]) == 0
    pages = render(subs.load_submissions(board)[0])
    row = f"reinforce (needlebench-reinforce 0.1.0, source {origin['source_sha256'][:10]})"
    assert row in pages["README.md"].decode()
    assert "reward (declared)" in pages["README.md"].decode()
    [submitted] = (board / "submissions").glob("reinforce--*.json")

    # verify: refused without --trust-code, replayed with it, at the recorded source digest
    capsys.readouterr()
    args = ["leaderboard", "verify", str(submitted), "--checkpoint", str(ckpt), "--dir", str(board)]
    _one_line(capsys, main(args), "outside code", "--trust-code")
    assert main(args + ["--trust-code"]) == 0
    record = json.loads((board / "verifications" / submitted.name).read_text())
    assert record["code"] == {"entry": ENTRY, "distribution": "needlebench-reinforce",
                              "version": "0.1.0", "source_sha256": origin["source_sha256"]}
    assert "replay-verified" in render(subs.load_submissions(board)[0])["README.md"].decode()

    # an origin edited by hand is refused by verify: never shown as replay-verified
    edited = json.loads(file.read_text())
    edited["agent"]["origin"]["version"] = "9.9.9"
    (tmp_path / "edited.json").write_text(json.dumps(edited))
    other = tmp_path / "lb2"
    assert main(["leaderboard", "submit", str(tmp_path / "edited.json"), "--dir", str(other)]) == 0
    [forged] = (other / "submissions").glob("*.json")
    capsys.readouterr()
    _one_line(capsys, main(["leaderboard", "verify", str(forged), "--checkpoint", str(ckpt),
                            "--dir", str(other), "--trust-code"]), "version '0.1.0'", "'9.9.9'")
    assert not (other / "verifications").exists()
    assert "9.9.9, source" in render(subs.load_submissions(other)[0])["README.md"].decode()

    # the same code is what verify replays: a changed source is refused, and none of it runs
    source = plugin / "needlebench_reinforce" / "agent.py"
    ran = tmp_path / "it-ran"
    source.write_text(f"open({str(ran)!r}, 'w').close()\n" + source.read_text())
    import sys

    for name in [m for m in sys.modules if m.startswith("needlebench_reinforce")]:
        del sys.modules[name]
    _one_line(capsys, main(args + ["--trust-code"]), "source digest", "not the code that made it")
    assert not ran.exists() and "needlebench_reinforce.agent" not in sys.modules


def test_weights_from_anywhere_and_marks_evaluated_afterwards(plugin, tmp_path, capsys):
    """A checkpoint without run.json (built with --set, then load), and a training protocol's
    marks saved by one's own loop and evaluated afterwards."""
    agent = lookup("reinforce").build(needlebench.agents.resolve("reinforce", seed=3,
                                                                 overrides={"lr": "0.001"}))
    saver = SaveAtMarks(TINY.id, str(tmp_path / "ckpts" / "step-{step}"), agent.save)
    from needlebench.protocols.runner import env_factory

    agent.train(env_factory("NeedlePick-Standard-v0", agent), TINY.train_steps,
                lambda step, scalars=None: saver(step), tmp_path)
    assert saver.saved == [10, 20]
    assert main(["eval", "--agent", "reinforce", "--set", "lr=0.001", "--seed", "3",
                 "--checkpoint", str(tmp_path / "ckpts" / "step-20"), "--trained-steps", "20",
                 "--protocol", TRANSFER.id, "--out", str(tmp_path / "out")]) == 0
    assert main(["eval", "--agent", "reinforce", "--set", "lr=0.001", "--seed", "3",
                 "--checkpoints", str(tmp_path / "ckpts" / "step-{step}"), "--protocol", TINY.id,
                 "--out", str(tmp_path / "out")]) == 0
    files = {results.load(p)["protocol"]: results.load(p) for p in (tmp_path / "out").glob("*.json")}
    assert all(results.problems(d) == [] for d in files.values())
    assert files[TRANSFER.id]["evaluations"][0]["step"] == 20
    marks = files[TINY.id]
    assert marks["agent"]["evaluated"] == "after-training"
    assert [e["step"] for e in marks["evaluations"]] == [10, 20]
    assert marks["agent"]["overrides"] == {"lr": 0.001} and marks["seeds"]["train"] == 3
    # a missing mark is named before anything is evaluated
    shutil.rmtree(tmp_path / "ckpts" / "step-10")
    _one_line(capsys, main(["eval", "--agent", "reinforce", "--protocol", TINY.id,
                            "--checkpoints", str(tmp_path / "ckpts" / "step-{step}"),
                            "--out", str(tmp_path / "none")]), "step-10")
    assert not (tmp_path / "none").exists() or not list((tmp_path / "none").glob("*.json"))


def test_a_callable_is_evaluated_into_a_valid_file(tmp_path, monkeypatch):
    monkeypatch.setitem(PROTOCOLS, TRANSFER.id, TRANSFER)

    class Lift:
        def __init__(self):
            self.resets = 0

        def reset(self):
            self.resets += 1

        def __call__(self, obs):
            return 5

    policy = Lift()
    path = needlebench.evaluate(policy, TRANSFER.id, obs_mode="state", name="always-up",
                                supervision="none", out=tmp_path)
    data = results.load(path)
    assert results.problems(data) == [] and policy.resets == 4
    assert data["agent"]["origin"]["entry"].endswith(":test_a_callable_is_evaluated_into_a_valid_file"
                                                     ".<locals>.Lift")
    with pytest.raises(ValueError, match="unknown supervision 'learned'"):
        needlebench.evaluate(policy, TRANSFER.id, obs_mode="state", name="x",
                             supervision="learned", out=tmp_path)


BAD = textwrap.dedent('''
    import numpy as np
    from needlebench.agents import Agent

    class Good(Agent):
        supervision = "none"
        def act(self, obs):
            return 0

    class NoSupervision(Agent):
        def act(self, obs):
            return 0

    class Unknown(Good):
        supervision = "vibes"

    class NotAnAgent:
        supervision = "none"

    def returning(value):
        class Returns(Good):
            def act(self, obs):
                return value
        return Returns

    Nine, Minus, Half, Nothing, Array, NaN = (returning(v) for v in
        (9, -1, 2.5, None, np.array([1]), float("nan")))

    class Raises(Good):
        def act(self, obs):
            raise RuntimeError("no idea")

    class Early(Good):
        def train(self, make_env, steps, callback, run_dir, start_step=0, demo_steps=0):
            for t in range(start_step, steps // 2):
                callback(t + 1)

    class Past(Good):
        def train(self, make_env, steps, callback, run_dir, start_step=0, demo_steps=0):
            for t in range(start_step, steps + 5):
                callback(t + 1)

    class Silent(Good):
        def save(self, directory):
            pass
''')


@pytest.mark.parametrize("agent, words", [
    ("bad_agents:", ["is not package.module:ClassName"]),
    ("bad agents:Good", ["is not package.module:ClassName"]),
    ("missing_module_xyz:Good", ["cannot import 'missing_module_xyz'"]),
    ("bad_agents:Absent", ["has no 'Absent'"]),
    ("bad_agents:NotAnAgent", ["not a subclass of needlebench.agents.Agent"]),
    ("bad_agents:NoSupervision", ["must declare supervision"]),
    ("bad_agents:Unknown", ["unknown supervision 'vibes'"]),
    ("bad_agents:Nine", ["act returned 9, outside Discrete(9)", "episode seed"]),
    ("bad_agents:Minus", ["act returned -1"]),
    ("bad_agents:Half", ["act returned 2.5 (float)"]),
    ("bad_agents:Nothing", ["act returned None"]),
    ("bad_agents:Array", ["act returned array([1]) (ndarray)"]),
    ("bad_agents:NaN", ["act returned nan"]),
    ("bad_agents:Raises", ["act raised RuntimeError: no idea"]),
    ("bad_agents:Early", ["train returned at step 10 of its 20 steps"]),
    ("bad_agents:Past", ["train reported step 21, past its 20 steps"]),
    ("bad_agents:Silent", ["save wrote nothing"]),
])
def test_outside_code_that_goes_wrong_is_one_line(tmp_path, monkeypatch, capsys, agent, words):
    (tmp_path / "bad_agents.py").write_text(BAD)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)
    code = main(["run", "--agent", agent, "--protocol", TINY.id, "--out", str(tmp_path / "out")])
    line = _one_line(capsys, code, *words)
    assert "agent '" in line  # it names the agent
    assert not list((tmp_path / "out").glob("*.json")) if (tmp_path / "out").exists() else True


def test_a_set_of_a_field_it_lacks_and_a_shadowing_plugin_are_refused(plugin, capsys, tmp_path):
    _one_line(capsys, main(["run", "--agent", "reinforce", "--set", "width=3", "--protocol",
                            TINY.id, "--out", str(tmp_path)]), "no hyperparameter 'width'",
              "valid: channels, entropy, gamma, lr")
    info = next(plugin.glob("*.dist-info"))
    (info / "entry_points.txt").write_text(f"[needlebench.agents]\nbc = {ENTRY}\nreinforce = {ENTRY}\n")
    assert main(["list"]) == 0
    assert "refused: shadows a built-in agent" in capsys.readouterr().out
    assert lookup("bc").origin is None  # the built-in, never the plugin


def test_a_checkpoint_s_record_never_imports_outside_code_unasked(plugin, tmp_path):
    from needlebench.agents import from_checkpoint

    main(["run", "--agent", "reinforce", "--protocol", TINY.id, "--out", str(tmp_path)])
    ckpt = next(tmp_path.glob("*/checkpoint"))
    with pytest.raises(ValueError, match="imports and runs that code"):
        from_checkpoint(ckpt)
    assert from_checkpoint(ckpt, trust_code=True).name == "reinforce"
    args = ["render", "--checkpoint", str(ckpt), "--out", str(tmp_path / "ep.png"), "--size", "32"]
    assert main(args) == 2
    assert main(args + ["--trust-code"]) == 0 and (tmp_path / "ep.png").is_file()


def test_an_sb3_loop_saves_at_the_protocol_s_marks(tmp_path, monkeypatch):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from needlebench.protocols.marks import sb3_callback
    from needlebench.tasks.wrappers import make_env

    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)
    venv = DummyVecEnv([lambda: make_env("NeedlePick-Standard-v0", "state")] * 2)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=16, n_epochs=1, seed=0)
    saved = []

    def save(directory):
        saved.append((directory.name, model.num_timesteps))
        (directory / "weights.txt").write_text("w")

    model.learn(24, callback=sb3_callback(TINY.id, str(tmp_path / "step-{step}"), save))
    venv.close()
    assert saved == [("step-10", 10), ("step-20", 20)]  # two envs: 10 and 20 are reached
