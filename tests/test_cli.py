import subprocess
import sys

import pytest
from PIL import Image

from needlebench.cli import main


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "NeedlePick-Large-Noise50-v0" in out and "NeedlePick-Random-v0" in out


@pytest.mark.parametrize("suffix", [".gif", ".png"])
def test_render_writes_an_image(tmp_path, capsys, suffix):
    out = tmp_path / f"episode{suffix}"
    assert main(["render", "--task", "NeedlePick-Large-v0", "--out", str(out), "--size", "48"]) == 0
    assert "success" in capsys.readouterr().out
    img = Image.open(out)
    assert img.size[1] == 48
    if suffix == ".gif":
        assert img.n_frames > 5
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temp file left behind


@pytest.mark.parametrize("args, message", [
    (["--task", "NeedlePick-Huge-v0"], "unknown task 'NeedlePick-Huge-v0'"),
    (["--out", "episode.mp4"], "'episode.mp4'"),
    (["--out", "/no/such/dir/e.gif"], "'/no/such/dir'"),
])
def test_render_bad_arguments(args, message):
    proc = subprocess.run([sys.executable, "-m", "needlebench.cli", "render", *args],
                          capture_output=True, text=True)
    assert proc.returncode != 0
    assert message in proc.stderr and "Traceback" not in proc.stderr
