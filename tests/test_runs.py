"""Runs: locks, faithful resume, run records, --set overrides, the smoke protocol's size."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import killed_at

from needlebench.agents import AGENTS, from_checkpoint, make_agent, resolve
from needlebench.agents.dreamer.config import PRESETS as DREAMER_PRESETS
from needlebench.agents.ppo import PPOAgent
from needlebench.agents.random import RandomAgent
from needlebench.agents.run_config import write_run_record
from needlebench.cli import main
from needlebench.protocols import results
from needlebench.protocols.digest import checkpoint_digest
from needlebench.protocols.run_dir import RunOptions, locked
from needlebench.protocols.runner import evaluate_checkpoint, train
from needlebench.protocols.specs import PROTOCOLS, Protocol
from needlebench.seeds import demo_seed, training_seed

TINY = Protocol(id="test-runs", note="test-sized", train_steps=60, eval_every=20, eval_episodes=2)
TASK = "NeedlePick-Standard-v0"


@pytest.fixture(autouse=True)
def tiny_protocol(monkeypatch):
    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)


def _evaluations(path):
    return json.loads(path.read_text())["evaluations"]


def test_a_second_run_into_a_locked_directory_is_refused(tmp_path):
    run_dir = tmp_path / f"random-{TASK}-{TINY.id}-s0"
    run_dir.mkdir()
    with locked(run_dir):  # another run holds it (flock conflicts across open files)
        with pytest.raises(ValueError, match=r"in use by process \d+"):
            train("random", TASK, TINY, 0, tmp_path, progress=False)
    assert not list(tmp_path.glob("*.json"))  # nothing written by the refused run
    train("random", TASK, TINY, 0, tmp_path, progress=False)  # released: runs


def test_cli_refuses_a_locked_run_with_one_line(tmp_path, capsys):
    run_dir = tmp_path / f"random-{TASK}-smoke-s0"
    run_dir.mkdir()
    with locked(run_dir):
        code = main(["run", "--agent", "random", "--protocol", "smoke", "--task", TASK,
                     "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "in use by process" in err[-1] and "Traceback" not in "".join(err)


@pytest.mark.parametrize("agent", ["random", "scripted"])
def test_a_run_killed_at_a_mark_and_resumed_gives_the_same_results(tmp_path, monkeypatch, agent):
    whole = _evaluations(train(agent, TASK, TINY, 0, tmp_path / "whole", progress=False))
    cls = type(make_agent(agent))
    plain = cls.train

    monkeypatch.setattr(cls, "train", killed_at(plain, 41))  # just after the mark at 40
    with pytest.raises(SystemExit, match="checkpoint at step 40"):
        train(agent, TASK, TINY, 0, tmp_path / "split", progress=False)
    monkeypatch.setattr(cls, "train", plain)
    resumed = _evaluations(train(agent, TASK, TINY, 0, tmp_path / "split", progress=False))
    assert resumed == whole
    assert [ep["seed"] for e in whole for ep in e["episodes"]] == TINY.eval_seeds(0) * 3


def test_a_run_killed_between_marks_resumes_from_its_checkpoint_every(tmp_path, monkeypatch):
    """``checkpoint_every`` saves between marks (no evaluation there); a resume starts from the
    last one, gives the run's results, and records the code that resumed it where it differs."""
    import needlebench.protocols.runner as runner

    whole = _evaluations(train("random", TASK, TINY, 0, tmp_path / "whole", progress=False,
                               options=RunOptions(checkpoint_every=15)))
    assert whole == _evaluations(train("random", TASK, TINY, 0, tmp_path / "plain",
                                       progress=False))
    plain = RandomAgent.train
    monkeypatch.setattr(RandomAgent, "train", killed_at(plain, 50))
    with pytest.raises(SystemExit, match="checkpoint at step 45"):
        train("random", TASK, TINY, 0, tmp_path / "split", progress=False,
              options=RunOptions(checkpoint_every=15))
    state = json.loads(next((tmp_path / "split").glob("*/progress.json")).read_text())
    assert state["step"] == 45 and [e["step"] for e in state["evaluations"]] == [20, 40]
    monkeypatch.setattr(RandomAgent, "train", plain)
    started = state["environment"]["git"]
    monkeypatch.setattr(runner, "environment", lambda: {"git": {"commit": "f" * 40,
                                                                "dirty": False}})
    path = train("random", TASK, TINY, 0, tmp_path / "split", progress=False)
    assert _evaluations(path) == whole
    data = json.loads(path.read_text())
    assert data["git"] == {**started, "resumed": [{"step": 45, "commit": "f" * 40,
                                                   "dirty": False}]}
    assert results.problems(data) == []
    with pytest.raises(ValueError, match="checkpoint_every must be a positive integer, got 0"):
        train("random", TASK, TINY, 0, tmp_path / "zero", progress=False,
              options=RunOptions(checkpoint_every=0))


def test_a_kill_between_the_checkpoint_and_its_progress_copy_resumes(tmp_path, monkeypatch):
    """The progress is saved inside the checkpoint: a kill after the checkpoint's rename and
    before the run folder's copy of the progress resumes from that checkpoint, as if unbroken."""
    whole = _evaluations(train("random", TASK, TINY, 0, tmp_path / "whole", progress=False,
                               options=RunOptions(checkpoint_every=15)))
    plain = results.write_json

    def killed(path, data):
        if Path(path).name == "progress.json" and data["step"] == 45:
            raise KeyboardInterrupt
        return plain(path, data)

    monkeypatch.setattr(results, "write_json", killed)
    with pytest.raises(SystemExit, match="checkpoint at step 45"):
        train("random", TASK, TINY, 0, tmp_path / "split", progress=False,
              options=RunOptions(checkpoint_every=15))
    run_dir = next((tmp_path / "split").iterdir())
    assert json.loads((run_dir / "progress.json").read_text())["step"] == 40  # the copy lags
    monkeypatch.setattr(results, "write_json", plain)
    path = train("random", TASK, TINY, 0, tmp_path / "split", progress=False,
                 options=RunOptions(checkpoint_every=15))
    assert _evaluations(path) == whole


def test_a_run_checkpointed_before_a_field_was_removed_resumes(tmp_path, monkeypatch):
    """A progress file of another config hash resumes where its checkpoint's config differs only
    by fields at their neutral value (a removed ``prefill_random=0``), and is refused else."""
    spec = Protocol(id="test-compat-resume", note="test", train_steps=40, eval_every=20, eval_episodes=1,
                    demo_steps=20)
    monkeypatch.setitem(PROTOCOLS, spec.id, spec)
    from needlebench.agents.dreamer.agent import Dreamer

    plain = Dreamer.train
    monkeypatch.setattr(Dreamer, "train", killed_at(plain, 21))
    with pytest.raises(SystemExit, match="checkpoint at step 20"):
        train("dreamerfd", TASK, spec, 0, tmp_path, preset="tiny", progress=False)
    monkeypatch.setattr(Dreamer, "train", plain)
    run_dir = next(p for p in tmp_path.iterdir() if p.is_dir())

    def saved_with(value):  # as the code before the field's removal wrote them, with the
        (run_dir / "checkpoint" / "progress.json").unlink(missing_ok=True)  # progress beside
        state = json.loads((run_dir / "progress.json").read_text())
        (run_dir / "progress.json").write_text(json.dumps({**state, "agent": "0" * 12}))
        for name in ("agent.json", "run.json"):
            data = json.loads((run_dir / "checkpoint" / name).read_text())
            data["config"]["prefill_random"] = value
            (run_dir / "checkpoint" / name).write_text(json.dumps(data))

    saved_with(500)
    with pytest.raises(ValueError, match="holds a run with another config"):
        train("dreamerfd", TASK, spec, 0, tmp_path, preset="tiny", progress=False)
    saved_with(0)
    data = json.loads(train("dreamerfd", TASK, spec, 0, tmp_path, preset="tiny",
                            progress=False).read_text())
    assert [e["step"] for e in data["evaluations"]] == [20, 40]


def test_random_agent_episodes_replay_alone():
    first, second = np.zeros(5, np.float32), np.ones(5, np.float32)

    def episode(agent, obs):
        agent.reset()
        return [agent.act(obs) for _ in range(30)]

    a = RandomAgent(seed=5)
    a_first, a_second = episode(a, first), episode(a, second)
    assert episode(RandomAgent(seed=5), second) == a_second != a_first
    assert episode(RandomAgent(seed=6), second) != a_second


def test_training_seeds_are_pure_and_never_evaluation_seeds():
    seeds = [training_seed(s, k) for s in range(3) for k in range(50)]
    assert seeds == [training_seed(s, k) for s in range(3) for k in range(50)]
    assert len(set(seeds)) == len(seeds) and min(seeds) >= 2**32


def test_demonstration_seeds_are_the_seed_s_own():
    """Each training seed gets demonstrations of its own (they were 10,000 + seed + k, so seeds
    0 and 1 shared all but one episode), never training or evaluation episodes."""
    demos = {s: set(range(demo_seed(s), demo_seed(s) + 5000)) for s in range(3)}
    assert not (demos[0] & demos[1]) and not (demos[1] & demos[2])
    assert min(demo_seed(s) for s in range(3)) > 2**33 - 1 >= max(
        training_seed(s, k) for s in range(3) for k in range(50))


def test_dreamer_resume_starts_its_next_episode_from_the_run_s_own_seed(tmp_path, monkeypatch):
    import needlebench.agents.dreamer.agent as dreamer

    spec = Protocol(id="test-dreamer-resume", note="test", train_steps=300, eval_every=150,
                    eval_episodes=1, demo_steps=30)
    monkeypatch.setitem(PROTOCOLS, spec.id, spec)
    calls = []
    monkeypatch.setattr(dreamer, "training_seed", lambda s, k: calls.append(k) or 2**32 + k)
    plain = dreamer.Dreamer.train

    def killed(self, make_env, steps, callback, *args, **kwargs):
        def cb(step, scalars=None):
            if step == 290:
                raise KeyboardInterrupt
            return callback(step, scalars)
        return plain(self, make_env, steps, cb, *args, **kwargs)

    monkeypatch.setattr(dreamer.Dreamer, "train", killed)
    with pytest.raises(SystemExit):
        train("dreamerfd", TASK, spec, 0, tmp_path, preset="tiny", progress=False)
    finished = len(list(tmp_path.glob("*/replay/ep-*.npz")))
    assert calls == list(range(finished + 1))  # one seed per episode, in order
    model = next(tmp_path.glob("*/checkpoint/model.pt"))
    kept = torch.load(model, weights_only=True)["replay_episodes"]
    assert 0 < kept < finished  # an episode finished between the mark at 150 and the kill
    calls.clear()
    monkeypatch.setattr(dreamer.Dreamer, "train", plain)
    train("dreamerfd", TASK, spec, 0, tmp_path, preset="tiny", progress=False)
    # Not seed + start_step: the run's next episode after its checkpoint's replay; the episodes
    # collected after the checkpoint were dropped, not learnt from.
    assert calls[0] == kept


def test_checkpoints_carry_a_run_record_and_rebuild_their_agent(tmp_path):
    quick = Protocol(id="paper-robustness", note="test", train_steps=0, eval_every=0, eval_episodes=1,
                     eval_tasks=("NeedlePick-Standard-v0",))
    train("ppo-state", TASK, TINY, 2, tmp_path, preset="tiny", progress=False,
          overrides={"n_epochs": "2"})
    ckpt = next(tmp_path.glob("ppo-state-*/checkpoint"))
    record = json.loads((ckpt / "run.json").read_text())
    assert {k: record[k] for k in ("agent", "preset", "seed", "task", "protocol", "step")} == {
        "agent": "ppo-state", "preset": "tiny", "seed": 2, "task": TASK, "protocol": TINY.id,
        "step": 60}
    assert record["overrides"] == {"n_epochs": 2} and record["config"]["n_epochs"] == 2
    agent = from_checkpoint(ckpt)
    assert isinstance(agent, PPOAgent) and agent.preset == "tiny" and agent.cfg.n_epochs == 2
    PROTOCOLS["paper-robustness"], saved = quick, PROTOCOLS["paper-robustness"]
    try:
        data = json.loads(evaluate_checkpoint(ckpt, "paper-robustness", tmp_path).read_text())
    finally:
        PROTOCOLS["paper-robustness"] = saved
    assert data["agent"]["preset"] == "tiny"  # was re-labelled `default` before run records
    assert next(tmp_path.glob("*-paper-robustness.json")).name.startswith(
        f"ppo-state-{TASK}-{TINY.id}-s2-")  # the training run's name, then the protocol
    assert data["seeds"]["train"] == 2 and data["agent"]["overrides"] == {"n_epochs": 2}
    (ckpt / "run.json").unlink()
    with pytest.raises(ValueError, match="has no run.json"):
        from_checkpoint(ckpt)


def test_results_carry_the_digest_of_their_checkpoint(tmp_path, monkeypatch):
    data = json.loads(train("random", TASK, TINY, 0, tmp_path, progress=False).read_text())
    ckpt = next(tmp_path.glob("random-*/checkpoint"))
    assert results.problems(data) == []
    assert data["checkpoint"] == checkpoint_digest(ckpt)  # the final checkpoint's, after step 60
    assert data["checkpoint"]["files"] == len([p for p in ckpt.rglob("*") if p.is_file()]) >= 2
    assert json.loads((ckpt / "run.json").read_text())["step"] == 60
    monkeypatch.setitem(PROTOCOLS, "paper-robustness", Protocol(
        id="paper-robustness", note="test", train_steps=0, eval_every=0, eval_episodes=1, eval_tasks=(TASK,)))
    evaluated = json.loads(evaluate_checkpoint(ckpt, "paper-robustness", tmp_path).read_text())
    assert evaluated["checkpoint"] == data["checkpoint"] and results.problems(evaluated) == []
    meta = ckpt / "agent.json"
    raw = bytearray(meta.read_bytes())
    raw[-2] ^= 1  # one byte of one file
    meta.write_bytes(bytes(raw))
    assert checkpoint_digest(ckpt)["sha256"] != data["checkpoint"]["sha256"]
    meta.rename(ckpt / "agent2.json")  # a renamed file too
    assert checkpoint_digest(ckpt)["sha256"] != data["checkpoint"]["sha256"]
    bad = dict(data, checkpoint={"sha256": "x" * 64, "files": 3})
    assert any(p.startswith("schema: checkpoint/sha256") for p in results.problems(bad))
    old = {k: v for k, v in data.items() if k != "checkpoint"}
    assert results.problems(old) == []  # optional: files written before it still validate


def test_overrides_are_typed_recorded_and_get_their_own_run(tmp_path):
    path = train("dreamerfd", TASK, TINY, 0, tmp_path, preset="tiny", progress=False,
                 overrides={"batch": "3", "eval_sample": "true", "lr_actor": "5e-4"})
    data = json.loads(path.read_text())
    assert data["agent"]["overrides"] == {"batch": 3, "eval_sample": True, "lr_actor": 5e-4}
    assert data["agent"]["config"]["batch"] == 3 and results.problems(data) == []
    plain = train("dreamerfd", TASK, TINY, 0, tmp_path, preset="tiny", progress=False)
    assert plain != path and json.loads(plain.read_text())["agent"]["overrides"] == {}


@pytest.mark.parametrize("overrides, message", [
    ({"batchx": "3"}, "no hyperparameter 'batchx'; valid: adam_eps, batch"),
    ({"batch": "three"}, "batch='three' is not of type int"),
    ({"batch": "0"}, "batch must be at least 1"),
    ({"eval_sample": "maybe"}, "is not of type bool"),
    ({"grad_clip": "-1"}, "grad_clip must be finite and non-negative"),
    ({"bc": "nan"}, "bc must be finite"),
    ({"obs": "rgb"}, "obs must be 'dsa' or 'mixed'"),
])
def test_bad_overrides_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        make_agent("dreamerfd", preset="tiny", overrides=overrides)


def test_an_override_equal_to_the_preset_is_no_override():
    run = resolve("dreamerfd", preset="tiny", overrides={"batch": "4", "length": "6"})
    assert run.overrides == {"length": 6}  # tiny's batch is 4 already


def test_bad_checkpoints_are_one_clear_error(tmp_path):
    train("dreamerfd", TASK, TINY, 0, tmp_path, preset="tiny", progress=False)
    ckpt = next(tmp_path.glob("*/checkpoint"))
    record = json.loads((ckpt / "run.json").read_text())
    for key, value in (("agent", ["x"]), ("overrides", [1, 2]), ("seed", "abc"), ("step", "x")):
        (ckpt / "run.json").write_text(json.dumps({**record, key: value}))
        with pytest.raises(ValueError, match=f"{key} must be"):
            from_checkpoint(ckpt)
    (ckpt / "run.json").write_text(json.dumps(record))
    (ckpt / "model.pt").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="cannot load"):
        from_checkpoint(ckpt)
    (ckpt / "model.pt").unlink()
    with pytest.raises(ValueError, match="cannot load"):
        from_checkpoint(ckpt)


def test_every_agent_refuses_unknown_presets_and_hyperparameters():
    for name, spec in AGENTS.items():
        with pytest.raises(ValueError, match="'nonsense'"):
            make_agent(name, preset="nonsense")
        with pytest.raises(ValueError, match="nope"):
            make_agent(name, preset=spec.presets[-1] if spec.presets else None,
                       overrides={"nope": "1"})


@pytest.mark.parametrize("args, message", [
    (["run", "--device", "nope", "--agent", "random"], "unknown torch device 'nope'"),
    (["run", "--device", "cuda", "--agent", "random"], "CUDA is not available"),
    (["demos", "--out", "FILE"], "is a file"),
    (["demos", "--seed", "-1"], "--seed: must be at least 0, got -1"),
    (["render", "--seed", "-1"], "--seed: must be at least 0, got -1"),
    (["render", "--out", "FILE/x.png"], "is not a directory"),
    (["demos", "--steps", "-5"], "--steps: must be at least 1, got -5"),
    (["run", "--agent", "random", "--preset", "nonsense"], "has no presets, got preset 'nonsense'"),
    (["run", "--agent", "random", "--preset", "small"], "agent 'random' has no presets"),
    (["run", "--agent", "random", "--out", ""], "--out: empty path"),
    (["run", "--agent", "random", "--out", "FILE"], "is a file"),
    (["run", "--agent", "random", "--seed", "9" * 300], "--seed: must be below 2**31"),
    (["run", "--agent", "dreamerfd", "--set", "batch"], "--set expects key=value"),
    (["run", "--agent", "random", "--checkpoint-every", "0"],
     "--checkpoint-every: must be at least 1, got 0"),
    (["eval", "--checkpoint", "FILE"], "has no run.json"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, args, message):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("x")
    with pytest.raises(SystemExit) as exit_:
        raise SystemExit(main(args))
    err = capsys.readouterr().err
    assert exit_.value.code == 2, err
    assert len(err.strip().splitlines()) == 1 and message in err and "Traceback" not in err


def test_smoke_is_small_for_every_agent_that_has_its_preset():
    smoke = PROTOCOLS["smoke"]
    assert (smoke.train_steps, smoke.demo_steps) == (400, 300)
    assert smoke.eval_episodes * len(smoke.eval_steps()) <= 6
    cfg = DREAMER_PRESETS[smoke.preset]
    updates = cfg.pretrain_updates + smoke.train_steps // cfg.train_every * cfg.train_updates
    assert updates <= 150 and cfg.batch * cfg.length <= 80  # ~30 s of `small`-sized updates
    assert {n for n, s in AGENTS.items() if smoke.preset in s.presets} >= {"dreamerfd"}


def test_a_run_prints_its_phases_without_a_terminal(tmp_path, capsys, monkeypatch):
    spec = Protocol(id="test-phases", note="test", train_steps=40, eval_every=20, eval_episodes=1,
                    demo_steps=20)
    monkeypatch.setitem(PROTOCOLS, spec.id, spec)
    train("dreamerfd", TASK, spec, 0, tmp_path, preset="tiny")
    err = capsys.readouterr().err
    for phase in ("demonstrations: collecting 20 steps", "pretraining: 2 updates",
                  "training: 1 updates every 10 steps", "step 20: evaluation success",
                  "step 40: evaluation success"):
        assert phase in err, err


def test_a_checkpoint_saved_before_a_field_existed_still_loads(tmp_path):
    """A config field added later (bc_set) at the value that does what the old code did: the
    checkpoint loads; a missing field that changes behaviour (bc_skip) is refused."""
    run = resolve("dreamerfd", preset="tiny", seed=4, task=TASK, protocol="quick-train")
    agent = make_agent("dreamerfd", preset="tiny", seed=4)
    agent.save(tmp_path)
    write_run_record(tmp_path, run, step=10)

    def drop(key):
        for name in ("agent.json", "run.json"):
            data = json.loads((tmp_path / name).read_text())
            data["config"].pop(key)
            (tmp_path / name).write_text(json.dumps(data))

    drop("bc_set")
    loaded = from_checkpoint(tmp_path)
    assert loaded.cfg == agent.cfg
    drop("bc_skip")
    with pytest.raises(ValueError, match="config"):
        from_checkpoint(tmp_path)


# Per agent name: a field (the one its variant changes, where it is a variant) set with --set.
SET_FIELDS = {
    "dreamerfd": ("bc", "0.5", 0.5), "dreamerv2": ("bc", "1.0", 1.0),
    "dreamerv2-no-demos": ("demos", "true", True),
    "dreamerfd-no-bc": ("bc", "1.0", 1.0), "dreamerfd-no-actor-grad": ("reinforce", "1", 1.0),
    "dreamerfd-no-dsa": ("obs", "dsa", "dsa"), "dreamerfd-no-clutch": ("h_clutch", "6", 6),
    "bc": ("dagger", "true", True), "dagger": ("dagger", "false", False),
    "ppo": ("n_epochs", "2", 2), "ppo-state": ("n_epochs", "2", 2),
}


def test_every_agent_name_is_covered_by_the_set_test():
    assert set(SET_FIELDS) | {"random", "scripted"} == set(AGENTS)


@pytest.mark.parametrize("name", sorted(SET_FIELDS))
def test_set_is_applied_and_recorded_for_every_agent_name(name):
    key, text, value = SET_FIELDS[name]
    run = resolve(name, preset="tiny", overrides={key: text})
    assert run.config_dict()[key] == value and run.overrides == {key: value}
    assert make_agent(name, preset="tiny", overrides={key: text}).config()[key] == value


def test_list_shows_an_agents_settable_keys_on_its_variant(capsys):
    assert main(["list", "--agent", "dreamerv2", "--preset", "tiny"]) == 0
    out = capsys.readouterr().out
    assert "dreamerv2 (needlebench), preset tiny:" in out and "\n  bc                       0.0\n" in out
    assert "preset" not in out.split(":", 1)[1]  # the preset's name is not settable
