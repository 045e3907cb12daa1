"""A stranger's checkpoint is data: a crafted file of any agent kind is refused, its payload
never runs, for ``eval``, ``render --checkpoint``, a resume and ``leaderboard verify``."""

import base64
import json
import os
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from needlebench.agents import from_checkpoint
from needlebench.cli import main
from needlebench.protocols.digest import checkpoint_digest
from needlebench.protocols.runner import train
from needlebench.protocols.specs import PROTOCOLS, Protocol

TINY = Protocol(id="test-hostile-ckpt", note="test-sized", train_steps=40, eval_every=20, eval_episodes=2)
TASK = "NeedlePick-Standard-v0"
AGENTS = {"dreamerfd": "tiny", "bc": "tiny", "ppo": "tiny"}


@pytest.fixture(autouse=True)
def tiny_protocol(monkeypatch):
    monkeypatch.setitem(PROTOCOLS, TINY.id, TINY)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One genuine tiny run of each agent kind that learns: {agent: results file}."""
    out = tmp_path_factory.mktemp("runs")
    PROTOCOLS[TINY.id] = TINY
    try:
        return {agent: train(agent, TASK, TINY, 0, out, preset=preset, progress=False)
                for agent, preset in AGENTS.items()}
    finally:
        del PROTOCOLS[TINY.id]


class Payload:
    """Unpickling this runs a shell command that leaves ``marker``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def _copy_run(runs, agent, tmp_path) -> Path:
    """A copy of ``agent``'s run folder (its results file beside it removed): the run dir."""
    src = runs[agent].with_suffix("")
    dst = tmp_path / "runs" / src.name
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("lock"))
    return dst


def _legacy_ppo(checkpoint: Path) -> None:
    """Rewrite a PPO checkpoint as needlebench wrote it before: SB3's ``ppo.zip`` and a
    ``rng.pt`` holding numpy's state tuple."""
    agent = from_checkpoint(checkpoint)
    agent.model.save(checkpoint / "ppo.zip")
    torch.save({"torch": torch.get_rng_state(), "numpy": np.random.get_state()},
               checkpoint / "rng.pt")
    (checkpoint / "ppo.pt").unlink()


def _zip_replace(path: Path, member: str, content: bytes) -> None:
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members[member] = content
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)


def _serialised_entry(path: Path, key: str, evil: Payload) -> None:
    """Put a cloudpickled payload in entry ``key`` of an SB3 zip's ``data``, as SB3 writes one."""
    import cloudpickle

    data = json.loads(zipfile.ZipFile(path).read("data"))
    data[key] = {":type:": "<class 'function'>",
                 ":serialized:": base64.b64encode(cloudpickle.dumps(evil)).decode()}
    _zip_replace(path, "data", json.dumps(data).encode())


def _torch_bytes(obj) -> bytes:
    import io

    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _poison(run_dir: Path, where: str, marker: Path) -> Path:
    """Plant a payload (or an oversized or over-deep record) at ``where``; the file's path."""
    ckpt = run_dir / "checkpoint"
    evil = Payload(marker)
    if where in ("model.pt", "ppo.pt"):
        torch.save({"net": evil}, ckpt / where)
        return ckpt / where
    if where == "labelled.npz":
        np.savez(ckpt / where, obs=np.array([evil], dtype=object))
        return ckpt / where
    if where == "replay":
        path = run_dir / "replay" / "ep-000000.npz"  # a finished episode, as the replay saves it
        path.parent.mkdir(exist_ok=True)
        np.savez(path, image=np.array([evil], dtype=object))
        return path
    if where.startswith("ppo.zip"):
        _legacy_ppo(ckpt)
        if where.startswith("ppo.zip:data"):  # a serialised entry where a number belongs
            _serialised_entry(ckpt / "ppo.zip", where.split(":")[2], evil)
        else:
            _zip_replace(ckpt / "ppo.zip", where.split(":")[1], _torch_bytes({"w": evil}))
        return ckpt / "ppo.zip"
    if where == "rng.pt":
        _legacy_ppo(ckpt)
        torch.save({"numpy": evil}, ckpt / "rng.pt")
        return ckpt / "rng.pt"
    name, kind = where.split(":")  # a JSON record: oversized or nested too deeply
    path = (run_dir if name == "progress.json" else ckpt) / name
    record = json.loads(path.read_text())
    if kind == "big":
        record["pad"] = "x" * 5_000_001
    else:
        record["pad"] = json.loads("[" * 40 + "]" * 40) if kind == "deep" else None
        text = json.dumps(record)
        if kind == "deeper":  # too deep for Python's own parser
            text = text[:-1] + ', "deeper": ' + "[" * 100_000 + "]" * 100_000 + "}"
        path.write_text(text)
        if name == "progress.json":  # the checkpoint's copy is the one a resume reads
            (ckpt / name).write_text(text)
        return path
    path.write_text(json.dumps(record))
    if name == "progress.json":
        (ckpt / name).write_text(json.dumps(record))
    return path


def _refused(capsys, code: int, path: Path, marker: Path) -> str:
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert not marker.exists(), "the payload ran"
    lines = err.splitlines()  # a resume prints its phase line first
    assert "Traceback" not in err and lines[-1].startswith("needlebench: "), err
    assert path.name in lines[-1] and sum(line.startswith("needlebench") for line in lines) == 1, err
    return lines[-1]


def _args(command: str, run_dir: Path, agent: str, tmp_path: Path) -> list[str]:
    ckpt = str(run_dir / "checkpoint")
    if command == "eval":
        return ["eval", "--checkpoint", ckpt, "--protocol", "paper-transfer",
                "--out", str(tmp_path / "evals")]
    if command == "render":
        return ["render", "--checkpoint", ckpt, "--out", str(tmp_path / "ep.png")]
    if command == "resume":
        return ["run", "--agent", agent, "--preset", AGENTS[agent], "--protocol", TINY.id,
                "--task", TASK, "--out", str(run_dir.parent)]
    # verify: the submitter hands in a results file naming the crafted checkpoint's digest
    data = json.loads(Path(str(run_dir) + ".json").read_text())
    data["checkpoint"] = checkpoint_digest(ckpt)
    results = tmp_path / "submitted.json"
    results.write_text(json.dumps(data))
    return ["leaderboard", "verify", str(results), "--checkpoint", ckpt,
            "--dir", str(tmp_path / "lb")]


CASES = [("dreamerfd", "model.pt"), ("bc", "model.pt"), ("bc", "labelled.npz"),
         ("ppo", "ppo.pt"), ("ppo", "ppo.zip:data:num_timesteps"), ("ppo", "ppo.zip:policy.pth"),
         ("ppo", "ppo.zip:policy.optimizer.pth"), ("ppo", "rng.pt"),
         ("bc", "agent.json:big"), ("dreamerfd", "agent.json:deep"),
         ("ppo", "run.json:big"), ("bc", "run.json:deeper")]


@pytest.mark.parametrize("command", ["eval", "render", "resume", "verify"])
@pytest.mark.parametrize("agent, where", CASES)
def test_a_crafted_checkpoint_is_refused_and_its_payload_never_runs(runs, tmp_path, capsys,
                                                                     command, agent, where):
    run_dir = _copy_run(runs, agent, tmp_path)
    marker = tmp_path / "PAYLOAD-RAN"
    path = _poison(run_dir, where, marker)
    shutil.copy(runs[agent], str(run_dir) + ".json")
    if command == "resume":
        Path(str(run_dir) + ".json").unlink()
    args = _args(command, run_dir, agent, tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*.json"))
    _refused(capsys, main(args), path, marker)
    assert sorted(p.name for p in tmp_path.rglob("*.json")) == before  # no results written
    assert not (tmp_path / "lb" / "verifications").exists()


@pytest.mark.parametrize("where", ["replay", "progress.json:big", "progress.json:deep",
                                   "progress.json:deeper"])
def test_a_crafted_run_folder_is_refused_on_resume(runs, tmp_path, capsys, where):
    """What a resume reads beside the checkpoint: the replay's episodes, the progress."""
    run_dir = _copy_run(runs, "dreamerfd", tmp_path)
    marker = tmp_path / "PAYLOAD-RAN"
    path = _poison(run_dir, where, marker)
    _refused(capsys, main(_args("resume", run_dir, "dreamerfd", tmp_path)), path, marker)
    assert not Path(str(run_dir) + ".json").exists()


def test_a_checkpoint_from_before_loads_as_data_and_acts_as_sb3_loads_it(runs, tmp_path):
    """PPO checkpoints written before (SB3's zip) load through the safe path, and act as
    ``PPO.load`` (which unpickles, so only on our own file here) rebuilds them."""
    from stable_baselines3 import PPO

    ckpt = _copy_run(runs, "ppo", tmp_path) / "checkpoint"
    fresh = from_checkpoint(ckpt)
    _legacy_ppo(ckpt)
    legacy = from_checkpoint(ckpt)
    sb3 = PPO.load(ckpt / "ppo.zip", device="cpu")
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
        expect = int(sb3.predict(obs, deterministic=True)[0])
        assert fresh.act(obs) == legacy.act(obs) == expect
    assert legacy.model.num_timesteps == sb3.num_timesteps


def test_serialised_entries_of_an_sb3_zip_are_never_decoded(runs, tmp_path):
    """SB3 writes its schedules and spaces cloudpickled; they are rebuilt from our config, so a
    payload in one is never unpickled, and the checkpoint loads as the genuine one."""
    ckpt = _copy_run(runs, "ppo", tmp_path) / "checkpoint"
    genuine = from_checkpoint(ckpt)
    _legacy_ppo(ckpt)
    marker = tmp_path / "PAYLOAD-RAN"
    for key in ("lr_schedule", "clip_range", "observation_space", "policy_class"):
        _serialised_entry(ckpt / "ppo.zip", key, Payload(marker))
    loaded = from_checkpoint(ckpt)
    assert not marker.exists()
    obs = np.full((64, 64, 3), 128, np.uint8)
    assert loaded.act(obs) == genuine.act(obs)


def test_a_cloner_checkpoint_with_numpy_numbers_still_loads(runs, tmp_path):
    """Cloner checkpoints written before kept numpy integers in their progress."""
    ckpt = _copy_run(runs, "bc", tmp_path) / "checkpoint"
    state = torch.load(ckpt / "model.pt", weights_only=True)
    state["progress"] = {k: np.int64(v) for k, v in state["progress"].items()}
    torch.save(state, ckpt / "model.pt")
    assert from_checkpoint(ckpt).progress == {k: int(v) for k, v in state["progress"].items()}


def test_no_loader_in_the_package_can_unpickle():
    """The grep of the issue: no unsafe loader anywhere in ``needlebench/``."""
    root = Path(__file__).resolve().parents[1] / "needlebench"
    unsafe = re.compile(r"weights_only\s*=\s*False|allow_pickle\s*=\s*True|PPO\.load\(|"
                        r"pickle\.loads?\(|cloudpickle|json_to_data|load_from_zip_file")
    found = [f"{p.relative_to(root)}:{i}" for p in root.rglob("*.py")
             for i, line in enumerate(p.read_text().splitlines(), 1) if unsafe.search(line)]
    assert found == []
