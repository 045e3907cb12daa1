"""Runs stopped at a mark (``run --until``) and carried on into a longer protocol (``--from``)."""

import json

import pytest
import torch

from needlebench.cli import main
from needlebench.leaderboard.submissions import Record
from needlebench.protocols import results
from needlebench.protocols.run_dir import RunOptions
from needlebench.protocols.runner import train
from needlebench.protocols.specs import PROTOCOLS, Protocol

TASK = "NeedlePick-Standard-v0"
SHORT = Protocol(id="test-short", note="test-sized", train_steps=20, eval_every=20, eval_episodes=1,
                 demo_steps=30)
LONG = Protocol(id="test-long", note="test-sized", train_steps=40, eval_every=20, eval_episodes=1,
                demo_steps=30)
OTHER = Protocol(id="test-other", note="test-sized", train_steps=40, eval_every=40, eval_episodes=1,
                 demo_steps=30)


@pytest.fixture(autouse=True, scope="module")
def protocols():
    with pytest.MonkeyPatch.context() as patch:
        for spec in (SHORT, LONG, OTHER):
            patch.setitem(PROTOCOLS, spec.id, spec)
        yield


def _run(out, spec=LONG, seed=0, **options):
    return train("dreamerfd", TASK, spec, seed, out, preset="tiny", progress=False,
                 options=RunOptions(**options))


def _weights(path):
    state = torch.load(path / "checkpoint" / "model.pt", weights_only=True)
    return {k: state[k] for k in ("wm", "actor", "critic")}


def _same_weights(a, b) -> bool:
    return all(torch.equal(a[k][n], b[k][n]) for k in a for n in a[k])


@pytest.fixture(scope="module")
def whole(tmp_path_factory, protocols):
    """The long protocol run straight through: its results, final weights and run folder."""
    out = tmp_path_factory.mktemp("whole")
    path = train("dreamerfd", TASK, LONG, 0, out, preset="tiny", progress=False)
    return json.loads(path.read_text()), _weights(path.with_suffix("")), path.with_suffix("")


def test_a_run_carried_on_from_a_shorter_protocol_is_the_longer_run(tmp_path, whole):
    short = _run(tmp_path, SHORT)
    path = _run(tmp_path, continue_from=str(short.with_suffix("")))
    data = json.loads(path.read_text())
    assert data["evaluations"] == whole[0]["evaluations"]
    assert _same_weights(_weights(path.with_suffix("")), whole[1])  # bit for bit
    assert data["continued_from"]["protocol"] == SHORT.id and data["continued_from"]["step"] == 20
    assert data["continued_from"]["checkpoint"] == json.loads(short.read_text())["checkpoint"]
    assert results.problems(data) == []
    with pytest.raises(ValueError, match="already exists"):  # a finished run is not rerun
        _run(tmp_path, continue_from=str(short.with_suffix("")))


def test_a_run_stopped_at_a_mark_says_so_and_carries_on_to_the_whole_run(tmp_path, whole):
    path = _run(tmp_path, until=20)
    assert path.name.endswith("-at20.json")
    data = json.loads(path.read_text())
    assert data["stopped_at"] == 20 and [e["step"] for e in data["evaluations"]] == [20]
    assert data["evaluations"] == whole[0]["evaluations"][:1]
    assert results.problems(data) == []
    assert Record(path.name, data).group.variant == "tiny; stopped at 20 of 40"
    full = _run(tmp_path)
    assert json.loads(full.read_text())["evaluations"] == whole[0]["evaluations"]
    assert _same_weights(_weights(full.with_suffix("")), whole[1])
    with pytest.raises(ValueError, match="-at20.json' already exists"):
        _run(tmp_path, until=20)
    path.unlink()
    with pytest.raises(ValueError, match="is at step 40, past --until 20"):
        _run(tmp_path, until=20)


def test_stopped_and_continued_files_that_do_not_add_up_are_invalid(whole):
    data = dict(whole[0], stopped_at=30)
    assert any("stopped_at 30 is not a mark" in p for p in results.problems(data))
    data = dict(whole[0], stopped_at=20)
    assert any("do not follow protocol 'test-long' (every 20, stopped at 20)" in p
               for p in results.problems(data))
    origin = {"protocol": OTHER.id, "step": 40, "checkpoint": whole[0]["checkpoint"]}
    assert any("is not a beginning of 'test-long'" in p
               for p in results.problems(dict(whole[0], continued_from=origin)))


@pytest.mark.parametrize("case, message", [
    ("seed", "is a run of seed 0, not 1"),
    ("protocol", "ran protocol 'test-long', which is not the beginning of 'test-other'"),
    ("agent", "its training depends on its step budget"),
    ("until", "--until 30 is not a mark of 'test-long'"),
    ("empty", "is not a run folder with a checkpoint"),
])
def test_bad_continuations_are_one_clear_error(tmp_path, whole, case, message):
    source = tmp_path / "empty"
    (source / "checkpoint").mkdir(parents=True)
    run = whole[2]
    with pytest.raises(ValueError, match=message):
        if case == "seed":
            _run(tmp_path, seed=1, continue_from=str(run))
        elif case == "protocol":
            _run(tmp_path, OTHER, continue_from=str(run))
        elif case == "agent":
            train("random", TASK, LONG, 0, tmp_path, progress=False,
                  options=RunOptions(continue_from=str(run)))
        elif case == "until":
            _run(tmp_path, until=30)
        else:
            _run(tmp_path, continue_from=str(source))
    assert not list(tmp_path.glob("*.json"))


def test_cli_until_and_from(tmp_path, capsys):
    code = main(["run", "--agent", "random", "--protocol", "smoke", "--task", TASK, "--until",
                 "200", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0 and "-at200.json" in out
    code = main(["run", "--agent", "random", "--protocol", "smoke", "--task", TASK, "--until",
                 "250", "--out", str(tmp_path)])
    assert code == 2 and "--until 250 is not a mark of 'smoke'" in capsys.readouterr().err
