"""Evaluation in worker processes: the same results file as a serial run, failures named."""

import json
import os
from pathlib import Path

import pytest

from needlebench.cli import main
from needlebench.leaderboard.verify import verify
from needlebench.protocols.parallel import WorkerError, check_workers
from needlebench.protocols.run_dir import RunOptions
from needlebench.protocols.runner import evaluate_checkpoint, train
from needlebench.protocols.specs import PROTOCOLS, Protocol

TINY = Protocol(id="test-parallel", note="test-sized", train_steps=40, eval_every=20, eval_episodes=3)
TRANSFER = Protocol(id="paper-robustness", note="test", train_steps=0, eval_every=0, eval_episodes=3,
                    eval_tasks=("NeedlePick-Standard-v0", "NeedlePick-Small-v0"))
TASK = "NeedlePick-Standard-v0"
HOOKS = Path(__file__).with_name("eval_hooks")  # its sitecustomize: the workers' episode hook
TIMES = ("created_utc", "wall_time_s")


@pytest.fixture(autouse=True)
def tiny_protocols(monkeypatch):
    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)
    monkeypatch.setitem(PROTOCOLS, TRANSFER.id, TRANSFER)


def _untimed(path: Path) -> dict:
    data = json.loads(path.read_text())
    assert set(TIMES) <= set(data)
    return {k: v for k, v in data.items() if k not in TIMES}


def _checkpoint(tmp_path, agent="random", **kwargs):
    path = train(agent, TASK, TINY, 0, tmp_path / "runs", progress=False,
                 options=RunOptions(threads=1), **kwargs)
    return path, path.with_suffix("") / "checkpoint"


@pytest.mark.parametrize("agent", ["random", "scripted", "bc", "dreamerfd", "ppo"])
def test_workers_write_the_serial_file(tmp_path, agent):
    kwargs = {} if agent in ("random", "scripted") else {"preset": "tiny"}
    _, ckpt = _checkpoint(tmp_path, agent, **kwargs)
    serial = evaluate_checkpoint(ckpt, TRANSFER.id, tmp_path / "serial", workers=1, threads=1)
    parallel = evaluate_checkpoint(ckpt, TRANSFER.id, tmp_path / "parallel", workers=2)
    assert serial.name == parallel.name
    assert _untimed(serial) == _untimed(parallel)


@pytest.mark.parametrize("agent", ["bc", "dreamerfd"])
def test_marks_evaluated_by_workers_give_the_serial_training_file(tmp_path, agent):
    """Equal files and checkpoints, but for the wall time that the checkpoint's progress (and
    so its digest, the file's ``checkpoint``) carries."""
    files = [train(agent, TASK, TINY, 0, tmp_path / name, preset="tiny", progress=False,
                   options=RunOptions(threads=1, eval_workers=n))
             for name, n in (("serial", 1), ("parallel", 2))]
    data = [_untimed(path) for path in files]
    assert data[0].pop("checkpoint")["files"] == data[1].pop("checkpoint")["files"]
    assert data[0] == data[1]
    ckpts = [path.with_suffix("") / "checkpoint" for path in files]
    for name in sorted(p.name for p in ckpts[0].iterdir()):
        serial, parallel = ((c / name).read_bytes() for c in ckpts)
        if name == "progress.json":
            serial, parallel = ({k: v for k, v in json.loads(b).items() if k != "wall_time_s"}
                                for b in (serial, parallel))
        assert serial == parallel, name
    assert not (ckpts[1].parent / ".eval-agent").exists()


def test_verify_replays_in_workers_as_in_this_process(tmp_path):
    path, ckpt = _checkpoint(tmp_path, "bc", preset="tiny")
    here = verify(path, ckpt, episodes=3, dir=tmp_path / "lb", workers=1)
    assert verify(path, ckpt, episodes=3, dir=tmp_path / "lb", workers=2).episodes == here.episodes


def _hooked(monkeypatch, how: str, seed: int) -> None:
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        filter(None, [str(HOOKS), os.environ.get("PYTHONPATH")])))
    monkeypatch.setenv("NEEDLEBENCH_TEST_EPISODE", f"{how}:{seed}")


@pytest.mark.parametrize("how, says", [("raise", "RuntimeError: test hook"),
                                       ("die", "its worker died")])
def test_a_failing_worker_names_its_episode_and_writes_nothing(tmp_path, monkeypatch, capsys,
                                                               how, says):
    _, ckpt = _checkpoint(tmp_path)
    seed = TRANSFER.eval_seeds(0)[1]
    _hooked(monkeypatch, how, seed)
    with pytest.raises(WorkerError, match=f"episode NeedlePick-Standard-v0 seed {seed}: {says}"):
        evaluate_checkpoint(ckpt, TRANSFER.id, tmp_path / "out", workers=2)
    code = main(["eval", "--checkpoint", str(ckpt), "--protocol", TRANSFER.id, "--out",
                 str(tmp_path / "out"), "--workers", "2"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and f"NeedlePick-Standard-v0 seed {seed}" in err
    assert list((tmp_path / "out").iterdir()) == []


def test_worker_counts_are_checked_and_capped():
    assert check_workers(8, 3) == 3 and check_workers(None, 1) == 1 and check_workers(2, 10) == 2
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="workers must be a positive integer"):
            check_workers(bad, 10)
