"""``docs/your-agent.md``'s commands, run as written (paths included) on the example plugin."""

import glob
import re
import shlex
import shutil
from pathlib import Path

import pytest
from test_outside_agents import plugin  # noqa: F401  (the fixture: the example, installed)

from needlebench.cli import main

REPO = Path(__file__).resolve().parents[1]
GUIDE = REPO / "docs" / "your-agent.md"
#: Commands whose inputs the guide's own loop makes (20k steps), not a command before them.
OWN_LOOP = "--checkpoints"


def commands() -> list[str]:
    """Every ``needlebench`` command of the guide's bash blocks, continuation lines joined,
    comments dropped."""
    blocks = re.findall(r"```bash\n(.*?)```", GUIDE.read_text(), re.S)
    lines = [line.split("  #")[0].strip() for block in blocks
             for line in block.replace("\\\n", " ").splitlines()]
    return [line for line in lines if line.startswith("needlebench ")]


def test_the_guide_has_its_commands():
    found = commands()
    assert len(found) >= 9 and any(" --dir leaderboard" in c for c in found), found
    assert any("--checkpoint runs/reinforce-NeedlePick-Standard-v1-smoke-s0/checkpoint" in c
               for c in found)


@pytest.mark.slow
def test_the_guide_s_commands_pass_as_written(plugin, tmp_path, monkeypatch, capsys):  # noqa: F811
    shutil.copytree(REPO / "leaderboard", tmp_path / "leaderboard")
    monkeypatch.chdir(tmp_path)
    for command in commands():
        if OWN_LOOP in command:
            continue
        args = [part for arg in shlex.split(command)[1:]
                for part in (sorted(glob.glob(arg)) if "*" in arg else [arg])]
        assert main(args) == 0, (command, capsys.readouterr().err[-2000:])
    out = capsys.readouterr().out
    assert "replay-verified 3/3" in out and "reinforce" in out
    assert not list(Path("runs").glob("*/lock"))  # a finished run leaves no lock behind
    readme = (tmp_path / "leaderboard" / "README.md").read_text()
    assert re.search(r"reinforce \(needlebench-reinforce 0\.1\.0, source [0-9a-f]{10}\)", readme)
