import copy
import json
import math
import subprocess
import sys

import pytest

from needlebench.agents import AGENTS, register_agent
from needlebench.agents.random import RandomAgent
from needlebench.protocols import results
from needlebench.protocols.runner import evaluate_checkpoint, train
from needlebench.protocols.specs import PROTOCOLS, Protocol, get_protocol

TINY = Protocol(id="test-tiny", note="test-sized", train_steps=60, eval_every=20, eval_episodes=2)


@pytest.fixture(autouse=True)
def tiny_protocol(monkeypatch):
    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)


class Recorder(RandomAgent):
    """A random agent that logs what the runner asks of it, and can be interrupted."""

    name = "recorder"
    calls: list = []
    interrupt_at: int | None = None

    def act(self, obs):
        Recorder.calls.append(("act",))
        return super().act(obs)

    def train(self, make_env, steps, callback, run_dir, start_step=0, demo_steps=0):
        Recorder.calls.append(("train", start_step, steps))
        env = make_env()
        obs, _ = env.reset(seed=self.seed)
        for t in range(start_step, steps):
            obs, _, te, tr, _ = env.step(self.act(obs))
            if te or tr:
                obs, _ = env.reset()
                self.reset()
            if Recorder.interrupt_at is not None and t + 1 == Recorder.interrupt_at:
                Recorder.interrupt_at = None
                raise KeyboardInterrupt
            if callback(t + 1):
                Recorder.calls.append(("mark", t + 1))


@pytest.fixture
def recorder():
    register_agent(name="recorder", build=lambda run: Recorder(run.seed),
                   entry=f"{__name__}:Recorder", description="Logs what the runner asks of it.")
    Recorder.calls, Recorder.interrupt_at = [], None
    yield Recorder
    AGENTS.pop("recorder", None)


def test_protocol_table():
    assert PROTOCOLS["paper-train"].eval_steps()[:2] == [2000, 4000]
    assert len(PROTOCOLS["paper-train"].eval_steps()) == 70
    assert PROTOCOLS["paper-train"].eval_episodes == 20
    assert PROTOCOLS["paper-train"].demo_steps == 8000
    assert len(PROTOCOLS["paper-transfer"].eval_tasks) == 5
    assert PROTOCOLS["paper-robustness"].eval_episodes == 100
    q = PROTOCOLS["quick-train"]
    assert (q.train_steps, q.eval_every, q.eval_episodes) == (20_000, 2_000, 10)
    seeds = q.eval_seeds(0)
    assert seeds == q.eval_seeds(0) and not set(seeds) & set(q.eval_seeds(1))
    assert min(seeds) >= 1_000_000  # never a training seed
    with pytest.raises(ValueError, match="'fast'"):
        get_protocol("fast")


def test_schedule_evaluates_at_exact_marks_with_all_episodes(tmp_path, recorder):
    path = train("recorder", "NeedlePick-Standard-v0", TINY, 3, tmp_path)
    data = json.loads(path.read_text())
    assert [e["step"] for e in data["evaluations"]] == [20, 40, 60]
    assert all(e["n_episodes"] == 2 and len(e["episodes"]) == 2 for e in data["evaluations"])
    assert data["seeds"] == {"train": 3, "eval": TINY.eval_seeds(3)}
    assert [c for c in recorder.calls if c[0] == "mark"] == [("mark", 20), ("mark", 40), ("mark", 60)]
    assert results.problems(data) == []
    # Failures are counted: a random agent's episodes all end in timeouts, all recorded.
    assert all(not ep["success"] and ep["length"] == 100
               for e in data["evaluations"] for ep in e["episodes"])


def test_resume_after_interruption(tmp_path, recorder):
    recorder.interrupt_at = 47
    with pytest.raises(SystemExit, match="rerun the same command"):
        train("recorder", "NeedlePick-Standard-v0", TINY, 0, tmp_path)
    progress = json.loads(next(tmp_path.glob("*/progress.json")).read_text())
    assert progress["step"] == 40 and not list(tmp_path.glob("*.json"))  # no half results
    path = train("recorder", "NeedlePick-Standard-v0", TINY, 0, tmp_path)
    trains = [c for c in recorder.calls if c[0] == "train"]
    assert trains == [("train", 0, 60), ("train", 40, 60)]
    data = json.loads(path.read_text())
    assert [e["step"] for e in data["evaluations"]] == [20, 40, 60]


@pytest.fixture(scope="module")
def good_file(tmp_path_factory):
    return json.loads(train("random", "NeedlePick-Standard-v0", PROTOCOLS["smoke"], 0,
                            tmp_path_factory.mktemp("good")).read_text())


def _corrupt(data, how):
    d = copy.deepcopy(data)
    how(d)
    return d


CORRUPTIONS = {
    "success_rate": (lambda d: d["evaluations"][0].update(success_rate=1.0), "success_rate"),
    "n_episodes": (lambda d: d["evaluations"][0].update(n_episodes=7), "n_episodes"),
    "dropped failure": (lambda d: d["evaluations"][0]["episodes"].pop(), "n_episodes"),
    "mean_return": (lambda d: d["evaluations"][1].update(mean_return=5.0), "mean_return"),
    "nan": (lambda d: d["evaluations"][0].update(mean_return=math.nan), "nan"),
    "missing": (lambda d: d.pop("seeds"), "seeds"),
    "protocol": (lambda d: d.update(protocol="paper-train-v9"), "unknown protocol"),
    "task": (lambda d: d["task"].update(id="NeedlePick-Huge-v0"), "unknown task"),
    "steps": (lambda d: d["evaluations"][1].update(step=300), "evaluation steps"),
    "seeds": (lambda d: d["evaluations"][0]["episodes"][1].update(
        seed=d["evaluations"][0]["episodes"][0]["seed"]), "repeated"),
    "summary": (lambda d: d["summary"].update(best_success_rate=0.5), "summary.best_success_rate"),
    "schema": (lambda d: d.update(schema_version=7), "schema_version"),
    "extra": (lambda d: d.update(comment="hi"), "comment"),
    "train seed": (lambda d: d["seeds"].update(train=7), "seeds.eval are not"),
    "huge seed": (lambda d: d["seeds"].update(train=10**300), "maximum"),
    "created": (lambda d: d.update(created_utc="2024-13-01T00:00:00Z"), "created_utc"),
    "agent name": (lambda d: d["agent"].update(name="random "), "does not match"),
    "override key": (lambda d: d["agent"].update(overrides={"a b": 1}), "overrides"),
}


def test_good_results_file_validates(good_file):
    assert results.problems(good_file) == []
    assert good_file["schema_version"] == 1 and good_file["agent"]["name"] == "random"
    assert {"commit", "dirty"} <= set(good_file["git"])
    assert {"python", "torch", "needlebench"} <= set(good_file["versions"])
    hw = good_file["hardware"]  # what makes a seed repeat on one machine and not another
    assert {"cpu_model", "torch_cpu_capability", "cpu_count"} <= set(hw)
    assert hw["torch_cpu_capability"] in {"NO AVX", "DEFAULT", "AVX2", "AVX512", "ZVECTOR",
                                          "VSX", "SVE256"}


@pytest.mark.parametrize("kind", list(CORRUPTIONS))
def test_each_corruption_is_named(good_file, kind):
    how, words = CORRUPTIONS[kind]
    found = results.problems(_corrupt(good_file, how))
    assert found and any(words.lower() in line.lower() for line in found), found


def test_results_record_supervision(good_file):
    assert good_file["agent"]["supervision"] == "none"  # the runner writes agent.supervision
    old = _corrupt(good_file, lambda d: d["agent"].pop("supervision"))
    assert results.problems(old) == [] and results.supervision(old["agent"]) == "none"
    lie = _corrupt(good_file, lambda d: d["agent"].update(supervision="expert"))
    assert results.problems(lie) == ["agent.supervision 'expert' contradicts agent 'random', "
                                     "whose supervision is 'none'"]
    bogus = _corrupt(good_file, lambda d: d["agent"].update(supervision="teacher"))
    assert any(p.startswith("schema: agent/supervision") for p in results.problems(bogus))


@pytest.mark.parametrize("name, config, label", [
    ("random", {}, "none"), ("scripted", {}, "privileged"), ("ppo", {}, "reward"),
    ("ppo-state", {}, "privileged"), ("dreamerv2", {"demos": False}, "reward"),
    ("dreamerv2", {}, "reward+demos"), ("dreamerv2-no-demos", {"demos": False}, "reward"),
    ("dreamerfd", {"demos": True}, "reward+demos"), ("dreamerfd-no-dsa", {}, "reward+demos"),
    ("dreamerfd", {"demos": False}, "reward"), ("bc", {"obs": "dsa"}, "demos"),
    ("bc", {"obs": "state"}, "privileged"), ("dagger", {"obs": "mixed"}, "expert"),
    ("dagger", {"obs": "state"}, "privileged"), ("sac", {}, "unknown"),
])
def test_supervision_of_files_without_it(name, config, label):
    assert results.supervision({"name": name, "config": config}) == label


def test_the_rule_is_what_every_agent_reports():
    from needlebench.agents import AGENTS, make_agent
    from needlebench.agents.base import SUPERVISION
    from needlebench.protocols.supervision import LABELS, expected

    assert LABELS == tuple(SUPERVISION)
    assert results.schema()["properties"]["agent"]["properties"]["supervision"]["enum"] == \
        list(LABELS)
    for name, spec in AGENTS.items():
        preset = "tiny" if "tiny" in spec.presets else None
        fields = spec.fields(preset)
        variants = [{}] + [{k: v} for k, v in (("obs", "state"), ("demos", False),
                                               ("dagger", "dagger" not in name), ("aux", 1.0))
                                if k in fields]
        for overrides in variants:
            try:
                agent = make_agent(name, preset=preset, overrides=overrides or None)
            except ValueError:  # e.g. Dreamer refuses obs=state
                continue
            assert expected(name, agent.config()) == agent.supervision, (name, overrides)


def test_write_is_atomic(tmp_path):
    path = tmp_path / "r.json"
    with pytest.raises(ValueError):
        results.write_json(path, {"x": math.nan})
    assert list(tmp_path.iterdir()) == []


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "needlebench.cli", *args], capture_output=True,
                          text=True)


@pytest.mark.parametrize("args, message", [
    (["run", "--agent", "dreamerx"], "unknown agent 'dreamerx'"),
    (["run", "--task", "NeedlePick-Huge-v0"], "unknown task 'NeedlePick-Huge-v0'"),
    (["run", "--protocol", "fast"], "invalid choice: 'fast'"),
    (["run", "--agent", "random", "--out", "/proc/nope"], "not writable"),
    (["run", "--agent", "dreamerfd", "--preset", "huge"], "unknown preset 'huge'"),
    (["run", "--protocol", "paper-transfer"], "invalid choice: 'paper-transfer'"),
    (["eval", "--checkpoint", "/no/such/ckpt"], "not a needlebench checkpoint"),
])
def test_cli_bad_arguments(args, message):
    proc = _cli(*args)
    assert proc.returncode != 0
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_cli_validate(tmp_path, good_file):
    good = tmp_path / "good.json"
    good.write_text(json.dumps(good_file))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_corrupt(good_file, CORRUPTIONS["success_rate"][0])))
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    proc = _cli("validate", str(good), str(bad), str(junk))
    assert proc.returncode == 1
    lines = proc.stdout.splitlines()
    assert f"{good}: ok" in lines
    assert any(line.startswith(f"{bad}:") and "success_rate" in line for line in lines)
    assert any(line.startswith(f"{junk}:") and "not valid JSON" in line for line in lines)


def test_eval_checkpoint_of_another_agent_is_refused(tmp_path, recorder):
    train("recorder", "NeedlePick-Standard-v0", TINY, 0, tmp_path)
    ckpt = next(tmp_path.glob("*/checkpoint"))
    for name in ("agent.json", "run.json"):  # the agent's own metadata, then the run record
        meta = json.loads((ckpt / name).read_text())
        meta["agent"] = "no-such-agent"
        (ckpt / name).write_text(json.dumps(meta))
        with pytest.raises(ValueError, match="no-such-agent"):
            evaluate_checkpoint(ckpt, "paper-robustness", tmp_path)


def test_eval_protocol_on_a_checkpoint(tmp_path, monkeypatch):
    import needlebench.protocols.specs as specs

    quick_eval = Protocol(id="paper-robustness", note="test", train_steps=0, eval_every=0, eval_episodes=2,
                          eval_tasks=specs.ROBUSTNESS_TASKS)
    monkeypatch.setitem(PROTOCOLS, "paper-robustness", quick_eval)
    train("scripted", "NeedlePick-Standard-v0", TINY, 0, tmp_path)
    ckpt = next(tmp_path.glob("scripted-*/checkpoint"))
    path = evaluate_checkpoint(ckpt, "paper-robustness", tmp_path / "eval")
    data = json.loads(path.read_text())
    assert [e["task"] for e in data["evaluations"]] == list(specs.ROBUSTNESS_TASKS)
    assert all(e["success_rate"] == 1.0 for e in data["evaluations"])  # scripted sees no noise
    assert results.problems(data) == []


def test_ppo_schedule_is_aligned_to_env_steps(tmp_path):
    path = train("ppo-state", "NeedlePick-Standard-v0", TINY, 0, tmp_path, preset="tiny")
    data = json.loads(path.read_text())
    assert [e["step"] for e in data["evaluations"]] == [20, 40, 60]
    assert results.problems(data) == []


@pytest.mark.parametrize("agent, loss", [("ppo-state", "train/value_loss"),
                                         ("dreamerfd", "train/demo_image_nll")])
def test_training_scalars_reach_tensorboard(tmp_path, monkeypatch, agent, loss):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    # 220 steps: PPO's two environments each finish an episode (horizon 100)
    tiny = Protocol(id="test-tb", note="test-sized", train_steps=220, eval_every=110, eval_episodes=1,
                    demo_steps=30)
    monkeypatch.setitem(PROTOCOLS, tiny.id, tiny)
    train(agent, "NeedlePick-Standard-v0", tiny, 0, tmp_path, preset="tiny")
    events = EventAccumulator(str(next(tmp_path.glob("*/tb")))).Reload()
    tags = set(events.Tags()["scalars"])
    assert {"eval/success_rate", loss, "episode/return", "episode/success"} <= tags
    # a failure sums at most -0.001 a step and -0.1 at the timeout; a success gets +1
    returns = [e.value for e in events.Scalars("episode/return")]
    assert returns and all(r <= -0.1 - 99 * 0.001 + 1e-6 or r > 0 for r in returns)
    lengths = [e.value for e in events.Scalars("episode/length")]
    assert len(lengths) == len(returns) and all(1 <= n <= 100 for n in lengths)
