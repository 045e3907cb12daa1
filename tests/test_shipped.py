"""Checkpoints shipped with the leaderboard: acting weights only, found by digest, replayed."""

import json
import shutil
from pathlib import Path

import pytest

from needlebench.agents import from_checkpoint
from needlebench.cli import main
from needlebench.leaderboard import submissions as subs
from needlebench.leaderboard.shipped import CHECKPOINTS, SIZE_BUDGET, acting_of, ship
from needlebench.leaderboard.verify import Mismatch, verify
from needlebench.protocols.digest import checkpoint_digest
from needlebench.protocols.runner import env_factory, evaluate, train
from needlebench.protocols.specs import PROTOCOLS, Protocol
from needlebench.seeds import eval_seeds

TINY = Protocol(id="test-ship", note="test-sized", train_steps=40, eval_every=20, eval_episodes=3,
                demo_steps=30)
TASK = "NeedlePick-Standard-v0"
LEADERBOARD = Path(__file__).resolve().parents[1] / "leaderboard"


@pytest.fixture(scope="module")
def dreamer_run(tmp_path_factory):
    """A tiny DreamerfD run, submitted to a fresh leaderboard: (results, checkpoint, board)."""
    root = tmp_path_factory.mktemp("ship")
    with pytest.MonkeyPatch.context() as patch:
        patch.setitem(PROTOCOLS, TINY.id, TINY)
        path = train("dreamerfd", TASK, TINY, 0, root / "runs", preset="tiny", progress=False)
        yield subs.submit(path, root / "lb"), path.with_suffix("") / "checkpoint", root / "lb"


@pytest.fixture(autouse=True)
def tiny_protocol(monkeypatch):
    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)


def _size(folder):
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def test_shipped_weights_act_as_the_checkpoint_and_verify_by_digest(dreamer_run):
    sub, ckpt, board = dreamer_run
    folder = ship(sub, ckpt, board)
    assert folder.parent == board / CHECKPOINTS and ship(sub, ckpt, board) == folder  # once
    assert acting_of(folder) == json.loads(sub.read_text())["checkpoint"]
    assert _size(folder) < _size(ckpt) / 2 and _size(folder) < SIZE_BUDGET
    full, acting = from_checkpoint(ckpt), from_checkpoint(folder)
    seeds = eval_seeds(7, 2)
    episodes = [evaluate(a, env_factory(TASK, a)(), seeds) for a in (full, acting)]
    assert episodes[0] == episodes[1]
    with pytest.raises(ValueError, match="holds acting weights only"):
        acting.train(env_factory(TASK, acting), 10, lambda *a: None, folder)
    done = verify(sub, None, episodes=3, dir=board)  # found by the file's digest
    record = json.loads(done.record.read_text())
    assert record["checkpoint"] == acting_of(folder)
    assert record["replayed_from"] == checkpoint_digest(folder) != record["checkpoint"]
    assert subs.validate(board) == []


def test_only_the_file_s_own_checkpoint_ships_or_verifies(dreamer_run, tmp_path):
    sub, ckpt, board = dreamer_run
    other = train("dreamerfd", TASK, TINY, 1, tmp_path / "runs", preset="tiny", progress=False)
    with pytest.raises(ValueError, match="not the checkpoint it evaluated"):
        ship(other, ckpt, tmp_path / "lb")
    with pytest.raises(ValueError, match="no checkpoint shipped in"):
        verify(other, None, dir=tmp_path / "lb")
    folder = ship(sub, ckpt, board)
    with pytest.raises(Mismatch, match="nor shipped for it"):
        verify(other, folder, dir=tmp_path / "lb")
    assert not (tmp_path / "lb" / CHECKPOINTS).exists()


def test_cli_ship_then_verify_without_a_checkpoint(dreamer_run, capsys):
    sub, ckpt, board = dreamer_run
    assert main(["leaderboard", "ship", str(sub), "--checkpoint", str(ckpt), "--dir",
                 str(board)]) == 0
    assert main(["leaderboard", "verify", str(sub), "--episodes", "2", "--dir", str(board),
                 "--workers", "1"]) == 0
    assert "replay-verified 2/2" in capsys.readouterr().out


def _committed():
    """(submission, shipped folder) of every checkpoint shipped in this repository."""
    folders = sorted(p for p in (LEADERBOARD / CHECKPOINTS).glob("*") if p.is_dir())
    pairs = []
    for sub in sorted((LEADERBOARD / subs.SUBMISSIONS).glob("*.json")):
        digest = json.loads(sub.read_text()).get("checkpoint")
        pairs += [(sub, f) for f in folders if digest is not None and acting_of(f) == digest]
    return folders, pairs


def test_every_committed_checkpoint_belongs_to_a_submission_and_is_within_budget():
    folders, pairs = _committed()
    assert folders, "no checkpoint ships in leaderboard/checkpoints"
    assert {f for _, f in pairs} == set(folders)
    assert all(_size(f) <= SIZE_BUDGET for f in folders)


@pytest.mark.parametrize("sub, folder", _committed()[1][:1],
                         ids=lambda p: p.name if isinstance(p, Path) else p)
def test_a_committed_submission_replays_from_its_shipped_checkpoint(sub, folder, tmp_path):
    """As on a fresh clone: the shipped weights alone replay the file's episodes."""
    board = tmp_path / "lb"
    (board / subs.SUBMISSIONS).mkdir(parents=True)
    shutil.copy(sub, board / subs.SUBMISSIONS / sub.name)
    shutil.copytree(folder, board / CHECKPOINTS / folder.name)
    done = verify(board / subs.SUBMISSIONS / sub.name, None, episodes=2, dir=board)
    assert len(done.episodes) == 2 and done.record is not None
