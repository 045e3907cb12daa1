import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from needlebench.cli import main
from needlebench.protocols.results import load, problems
from needlebench.protocols.runner import evaluate_checkpoint, train
from needlebench.sweep import Grid, parse_seeds, read_grid, run_sweep, submit_new

HOOKS = Path(__file__).with_name("sweep_hooks")  # its sitecustomize: the workers' kill hook
KILL_ENV = "NEEDLEBENCH_SWEEP_TEST_KILL"

SMOKE = {"agents": ("random", "scripted"), "seeds": "0-1", "protocol": "smoke"}


@pytest.fixture(scope="module")
def kill_dir(tmp_path_factory):
    """One local Ray (2 CPUs) for the module; its workers see the test-only kill folder."""
    ray = pytest.importorskip("ray")
    folder = tmp_path_factory.mktemp("kill")
    saved = dict(os.environ)
    os.environ[KILL_ENV] = str(folder)  # the raylet started here passes both to its workers
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(HOOKS),
                                                             os.environ.get("PYTHONPATH")]))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
    yield folder
    ray.shutdown()
    os.environ.clear()
    os.environ.update(saved)


@pytest.fixture(scope="module")
def swept(kill_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    return out, run_sweep(Grid(**SMOKE), out, cpus_per_run=1, poll_s=0.2, stream=io.StringIO())


def test_parse_seeds():
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert parse_seeds("0,2,5") == (0, 2, 5)
    assert parse_seeds("5, 0-2,2") == (0, 1, 2, 5)
    assert parse_seeds([3, 1]) == (1, 3) and parse_seeds(7) == (7,)
    for bad in ("3-1", "a", "1-", "-2", "", [0, -1], [1.5], True):
        with pytest.raises(ValueError, match="seeds"):
            parse_seeds(bad)


def test_grid_file(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text('agents = ["dreamerfd", "random"]\nseeds = "0-2"\nprotocol = "smoke"\n'
                    'evaluate = ["paper-transfer"]\n[presets]\ndreamerfd = "tiny"\n')
    grid = Grid(**read_grid(path))
    assert grid.seeds == (0, 1, 2) and grid.presets == {"dreamerfd": "tiny"}
    jobs = grid.train_jobs()
    assert [j.name for j in jobs[:1] + grid.eval_jobs(jobs[0])] == [
        "dreamerfd-NeedlePick-Standard-v1-smoke-s0",
        "dreamerfd-NeedlePick-Standard-v1-smoke-s0-paper-transfer"]
    assert jobs[0].preset == "tiny" and jobs[-1].preset is None
    path.write_text('agents = ["random"]\nseed = 1\n')
    with pytest.raises(ValueError, match=r"unknown keys \['seed'\]"):
        read_grid(path)


@pytest.mark.parametrize("kw, message", [
    ({"agents": "nobody"}, "unknown agent 'nobody'"),
    ({"agents": "random", "tasks": "NeedlePick-Huge-v0"}, "'NeedlePick-Huge-v0'"),
    ({"agents": "random", "protocol": "paper-transfer"}, "does not train"),
    ({"agents": "random", "evaluate": "smoke"}, "'smoke' trains"),
    ({"agents": "random", "evaluate": "nope"}, "unknown protocol 'nope'"),
    ({"agents": "dreamerfd", "presets": {"dreamerfd": "nonsense"}},
     "unknown preset 'nonsense' for agent 'dreamerfd'"),
    ({"agents": "random,scripted", "preset": "nonsense"}, "preset 'nonsense'"),
    ({"agents": "random", "presets": {"ppo": "tiny"}}, "'ppo', which is not in the sweep"),
])
def test_bad_grid(kw, message):
    with pytest.raises(ValueError, match=message):
        Grid(**kw)


def test_sweep_matches_separate_runs(swept, tmp_path):
    out, result = swept
    assert result.launched == 4 and result.exit_code == 0
    assert [s.state for s in result.statuses] == ["done"] * 4
    for st in result.statuses:
        job = st.job
        direct = train(job.agent, job.task, job.protocol, job.seed, tmp_path, progress=False)
        data = load(st.file)
        assert problems(data) == []
        assert data["evaluations"] == load(direct)["evaluations"]
        assert st.file == out / direct.name


def test_rerun_does_no_work(swept, capsys):
    out, _ = swept
    again = run_sweep(Grid(**SMOKE), out, stream=io.StringIO())
    assert again.launched == 0 and again.exit_code == 0
    assert [s.state for s in again.statuses] == ["skipped"] * 4
    assert main(["sweep", "--agents", "random,scripted", "--seeds", "0,1", "--protocol", "smoke",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "skipped 4" in printed and "scripted" in printed and "IQM 1.00" in printed


def test_evaluations_run_on_each_finished_checkpoint(kill_dir, tmp_path):
    grid = Grid(agents="scripted", protocol="smoke", evaluate="paper-robustness")
    result = run_sweep(grid, tmp_path, poll_s=0.2, stream=io.StringIO())
    assert [(s.job.protocol, s.state) for s in result.statuses] == [
        ("smoke", "done"), ("paper-robustness", "done")]
    data = load(tmp_path / "scripted-NeedlePick-Standard-v1-smoke-s0-paper-robustness.json")
    assert problems(data) == [] and data["agent"]["trained_steps"] == 400
    assert result.statuses[1].success == 1.0  # the demonstrator, at every noise level
    submit_new(result, tmp_path / "board")
    assert len(result.submitted) == 2 and result.exit_code == 0
    submit_new(result, tmp_path / "board")  # the same files again: refused, reported
    assert len(result.rejected) == 2 and result.exit_code == 1


def test_an_evaluation_job_spreads_its_episodes_over_its_cpus(kill_dir, tmp_path):
    grid = Grid(agents="scripted", protocol="smoke", evaluate="paper-robustness")
    result = run_sweep(grid, tmp_path / "sweep", cpus_per_run=2, poll_s=0.2,
                       stream=io.StringIO())
    assert result.exit_code == 0
    swept = load(result.statuses[1].file)  # played by two worker processes in its Ray task
    alone = load(evaluate_checkpoint(tmp_path / "sweep" / result.statuses[0].job.run_name
                                     / "checkpoint", "paper-robustness", tmp_path, workers=1))
    assert swept["evaluations"] == alone["evaluations"] and swept["seeds"] == alone["seeds"]


def test_killed_worker_resumes_and_failure_is_reported(kill_dir, tmp_path):
    killed = "random-NeedlePick-Standard-v1-smoke-s2"
    (kill_dir / f"{killed}.kill").touch()  # its worker dies right after its first mark
    clash = tmp_path / "random-NeedlePick-Standard-v1-smoke-s3"  # another config's run
    clash.mkdir()
    (clash / "progress.json").write_text(json.dumps(
        {"step": 0, "evaluations": [], "wall_time_s": 0, "agent": "0123456789ab"}))
    lines = io.StringIO()
    result = run_sweep(Grid(agents="random", seeds="2-4", protocol="smoke"), tmp_path,
                       max_retries=1, poll_s=0.2, stream=lines)
    assert result.exit_code == 1
    states = {s.job.seed: s for s in result.statuses}
    assert [states[k].state for k in (2, 3, 4)] == ["done", "failed", "done"]
    assert "another config" in states[3].error and states[3].error in lines.getvalue()
    marks = [line.split() for line in (kill_dir / f"{killed}.log").read_text().splitlines()]
    assert [step for _, step in marks] == ["200", "400"]  # resumed at 400, 200 not redone
    assert marks[0][0] != marks[1][0]  # in a new worker process
    assert states[2].attempts == 2 and not (kill_dir / f"{killed}.kill").exists()
    assert problems(load(states[2].file)) == []


def test_a_retried_run_resumes_from_its_checkpoint_between_marks(kill_dir, tmp_path):
    killed = "random-NeedlePick-Standard-v1-smoke-s7"
    (kill_dir / f"{killed}.kill").touch()  # dies at its first checkpoint, before the first mark
    result = run_sweep(Grid(agents="random", seeds="7", protocol="smoke"), tmp_path,
                       max_retries=1, poll_s=0.2, stream=io.StringIO(), checkpoint_every=100)
    assert result.exit_code == 0 and result.statuses[0].attempts == 2
    marks = [line.split() for line in (kill_dir / f"{killed}.log").read_text().splitlines()]
    assert [step for _, step in marks] == ["100", "200", "300", "400"]  # resumed at 100
    assert marks[0][0] != marks[1][0] == marks[3][0]
    assert [e["step"] for e in load(result.statuses[0].file)["evaluations"]] == [200, 400]


def test_sweep_without_ray_or_with_bad_arguments(monkeypatch, capsys, tmp_path):
    assert main(["sweep", "--agents", "dreamerfd", "--preset", "nonsense", "--out",
                 str(tmp_path)]) == 2
    assert "unknown preset 'nonsense'" in capsys.readouterr().err
    assert main(["sweep", "--agents", "random", "--checkpoint-every", "0", "--out",
                 str(tmp_path)]) == 2
    assert "--checkpoint-every must be at least 1, got 0" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    assert main(["sweep", "--agents", "random"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'needlebench[sweep]'" in err


def test_ray_is_imported_lazily():
    code = ("import sys, gymnasium as gym, needlebench, needlebench.sweep, needlebench.cli;"
            "needlebench.cli.build_parser(); gym.make('NeedlePick-Standard-v1').close();"
            "print('ray' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False)
    assert proc.stdout.strip() == "False", proc.stderr


def test_a_local_rays_workers_keep_the_drivers_priority():
    code = ("import os, ray; from needlebench.sweep.driver import start_local; start_local(ray, 1)\n"
            "def niceness():\n    return os.nice(0)\n"
            "print(ray.get(ray.remote(niceness).remote()), os.nice(0)); ray.shutdown()")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False)  # a Ray of its own: Ray's default niceness is 15
    worker, driver = proc.stdout.split()[-2:]
    assert worker == driver, proc.stderr


def test_a_job_s_results_file_is_kept_when_the_worker_wrote_it_never_replaced(tmp_path):
    from needlebench.sweep.driver import _keep

    path = tmp_path / "run.json"
    assert _keep(path, "{}") == path and path.read_text() == "{}"  # written
    assert _keep(path, "{}") == path  # the worker's own bytes, in a shared out
    with pytest.raises(ValueError, match="already exists"):
        _keep(path, '{"other": 1}')
    assert path.read_text() == "{}"
