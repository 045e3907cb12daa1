"""``needlebench leaderboard verify``: replays from the checkpoint, digest, records, the page."""

import json
import shutil

import pytest

from needlebench.agents import from_checkpoint
from needlebench.cli import main
from needlebench.leaderboard import submissions as subs
from needlebench.leaderboard.pages import render
from needlebench.leaderboard.verify import Mismatch, draw, verify
from needlebench.protocols import results
from needlebench.protocols.runner import env_factory, evaluate, evaluate_checkpoint, train
from needlebench.protocols.specs import PROTOCOLS, Protocol

TINY = Protocol(id="test-verify", note="test-sized", train_steps=40, eval_every=20, eval_episodes=4)
TRANSFER = Protocol(id="paper-robustness", note="test", train_steps=0, eval_every=0, eval_episodes=3,
                    eval_tasks=("NeedlePick-Standard-v0", "NeedlePick-Small-v0"))
TASK = "NeedlePick-Standard-v0"


@pytest.fixture(autouse=True)
def tiny_protocols(monkeypatch):
    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)
    monkeypatch.setitem(PROTOCOLS, TRANSFER.id, TRANSFER)


def _run(tmp_path, agent="random", seed=0, **kwargs):
    path = train(agent, TASK, TINY, seed, tmp_path / "runs", progress=False, **kwargs)
    return path, path.with_suffix("") / "checkpoint"


def _submitted(tmp_path, path):
    return subs.submit(path, tmp_path / "lb")


def test_a_genuine_file_is_verified_and_recorded(tmp_path):
    path, ckpt = _run(tmp_path)
    sub = _submitted(tmp_path, path)
    done = verify(sub, ckpt, episodes=3, dir=tmp_path / "lb")
    assert len(done.episodes) == 3 and done.record is not None
    record = json.loads(done.record.read_text())
    assert record["submission"] == sub.name and record["matched"] == record["replayed"] == 3
    assert record["checkpoint"] == json.loads(sub.read_text())["checkpoint"]
    assert {"torch", "pybullet", "numpy"} <= set(record["versions"])
    assert subs.validate(tmp_path / "lb") == []
    [rec] = subs.load_submissions(tmp_path / "lb")[0]
    assert rec.verification == record
    readme = render([rec])["README.md"].decode()
    assert "replay-verified 3/3" in readme


def test_episodes_are_drawn_from_the_last_mark_across_tasks(tmp_path):
    path, ckpt = _run(tmp_path)
    data = json.loads(path.read_text())
    picked = draw(data, "ab" * 32, 40, 3)
    assert len(picked) == 3 and {e["seed"] for e in picked} <= set(data["seeds"]["eval"])
    assert draw(data, "ab" * 32, 40, 3) == picked and len(draw(data, "ab" * 32, 40, 99)) == 4
    assert draw(data, "ab" * 32, 7, 3) == []
    evaluated = evaluate_checkpoint(ckpt, TRANSFER.id, tmp_path / "runs")
    picked = draw(json.loads(evaluated.read_text()), "cd" * 32, 40, 4)
    assert sorted(e["task"] for e in picked) == ["NeedlePick-Small-v0"] * 2 + [TASK] * 2
    assert len(verify(evaluated, ckpt, episodes=6).episodes) == 6


def _swap_outcomes(data):
    """Two episodes of the last evaluation trade outcomes: every aggregate still holds."""
    episodes = data["evaluations"][-1]["episodes"]
    i, j = next((i, j) for i in range(len(episodes)) for j in range(i)
                if (episodes[i]["return"], episodes[i]["length"])
                != (episodes[j]["return"], episodes[j]["length"]))
    for key in ("success", "return", "length"):
        episodes[i][key], episodes[j][key] = episodes[j][key], episodes[i][key]
    return data


def test_an_edited_episode_fails_naming_it_and_writes_nothing(tmp_path):
    path, ckpt = _run(tmp_path)
    forged = _swap_outcomes(json.loads(path.read_text()))
    assert results.problems(forged) == []  # the schema and the aggregates cannot see it
    target = tmp_path / "forged.json"
    target.write_text(json.dumps(forged))
    sub = _submitted(tmp_path, target)
    with pytest.raises(Mismatch, match=r"episode seed \d+ at step 40: the file has success"):
        verify(sub, ckpt, episodes=4, dir=tmp_path / "lb")
    assert not (tmp_path / "lb" / "verifications").exists()


def test_a_swapped_checkpoint_fails_on_the_digest(tmp_path):
    path, _ = _run(tmp_path, seed=0)
    _, other = _run(tmp_path, seed=1)
    with pytest.raises(Mismatch, match="not the checkpoint it evaluated"):
        verify(path, other)
    copy = tmp_path / "copy"
    shutil.copytree(path.with_suffix("") / "checkpoint", copy)
    (copy / "agent.json").write_text((copy / "agent.json").read_text() + " ")
    with pytest.raises(Mismatch, match="digest"):
        verify(path, copy)


def test_a_file_without_a_digest_is_tied_to_its_checkpoint_by_the_replay_alone(tmp_path):
    path, ckpt = _run(tmp_path)
    _, other = _run(tmp_path, seed=1)
    data = json.loads(path.read_text())
    del data["checkpoint"]  # as files written before results carried a digest
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    sub = _submitted(tmp_path, old)
    with pytest.raises(Mismatch, match="the file has success"):  # another policy's episodes
        verify(sub, other, episodes=4, dir=tmp_path / "lb")
    record = json.loads(verify(sub, ckpt, episodes=4, dir=tmp_path / "lb").record.read_text())
    assert record["checkpoint"] is None and record["replayed_from"]["sha256"]
    [rec] = subs.load_submissions(tmp_path / "lb")[0]
    assert "replay-verified 4/4; 1 without a digest" in render([rec])["README.md"].decode()


def test_cli_verifies_and_fails_with_one_line(tmp_path, capsys):
    path, ckpt = _run(tmp_path)
    _, other = _run(tmp_path, seed=1)
    assert main(["leaderboard", "verify", str(path), "--checkpoint", str(ckpt),
                 "--episodes", "2", "--dir", str(tmp_path / "lb")]) == 0
    out = capsys.readouterr().out
    assert "replay-verified 2/2" in out and "no record written" in out
    assert main(["leaderboard", "verify", str(path), "--checkpoint", str(other)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not verified" in err[0]


def test_records_that_break_a_rule_are_problems(tmp_path):
    path, ckpt = _run(tmp_path)
    sub = _submitted(tmp_path, path)
    record = verify(sub, ckpt, episodes=2, dir=tmp_path / "lb").record
    good = json.loads(record.read_text())
    folder = record.parent

    def problems_with(edit):
        rec = json.loads(json.dumps(good))
        edit(rec)
        record.write_text(json.dumps(rec))
        return [line for line in subs.validate(tmp_path / "lb") if "verifications/" in line]

    assert problems_with(lambda r: None) == []
    assert problems_with(lambda r: r["episodes"][0].update(length=1))
    assert problems_with(lambda r: r["episodes"][0].update(seed=5))
    assert problems_with(lambda r: r.update(matched=1))
    assert problems_with(lambda r: r.update(results_sha256="0" * 64))
    assert problems_with(lambda r: r["episodes"].append(r["episodes"][0]))
    record.write_text(json.dumps(good))
    (folder / "orphan.json").write_text(json.dumps(good))
    assert any("orphan.json: names no valid submission" in line
               for line in subs.validate(tmp_path / "lb"))
    (folder / "orphan.json").unlink()
    sub.unlink()  # the submission withdrawn: its record names nothing
    assert any("names no valid submission" in line for line in subs.validate(tmp_path / "lb"))


def test_unverified_rows_say_so(tmp_path):
    path, _ = _run(tmp_path)
    _submitted(tmp_path, path)
    [rec] = subs.load_submissions(tmp_path / "lb")[0]
    assert rec.verification is None
    assert "unverified" in render([rec])["README.md"].decode()


@pytest.mark.parametrize("agent", ["dreamerfd", "bc", "ppo-state", "scripted"])
def test_every_agent_kind_replays_its_episodes_alone(tmp_path, agent):
    """The last episode of a mark, replayed alone from the checkpoint, is the file's: acting
    samples are keyed by the episode, not by how many came before."""
    kwargs = {} if agent == "scripted" else {"preset": "tiny"}
    path, ckpt = _run(tmp_path, agent=agent, **kwargs)
    last = json.loads(path.read_text())["evaluations"][-1]["episodes"][-1]
    rebuilt = from_checkpoint(ckpt)
    env = env_factory(TASK, rebuilt)()
    try:
        assert evaluate(rebuilt, env, [last["seed"]]) == [last]
    finally:
        env.close()
    assert len(verify(path, ckpt, episodes=4).episodes) == 4
