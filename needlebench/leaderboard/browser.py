"""Headless Chromium: a rendered page's DOM and screenshots (for tests)."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path


def chromium() -> str | None:
    """The Chromium executable, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser") or (
        "/usr/bin/chromium" if Path("/usr/bin/chromium").is_file() else None)


def _chromium(html_path: str | os.PathLike, *flags: str, timeout: float = 60) -> str:
    exe = chromium()
    if exe is None:
        raise FileNotFoundError("chromium is not installed")
    with tempfile.TemporaryDirectory() as profile:
        done = subprocess.run(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--no-first-run", f"--user-data-dir={profile}",
             *flags, Path(html_path).resolve().as_uri()],
            capture_output=True, text=True, timeout=timeout, cwd=profile, check=False)
    if done.returncode:
        raise RuntimeError(f"chromium failed ({done.returncode}): {done.stderr[-2000:]}")
    return done.stdout


def dump_dom(html_path: str | os.PathLike) -> str:
    """The DOM of a page after headless Chromium has rendered it."""
    return _chromium(html_path, "--dump-dom")


def screenshot(html_path: str | os.PathLike, png_path: str | os.PathLike,
               size: tuple[int, int] = (1200, 1600)) -> Path:
    """Render a page with headless Chromium to a PNG."""
    png_path = Path(png_path).resolve()
    _chromium(html_path, f"--screenshot={png_path}", f"--window-size={size[0]},{size[1]}",
              "--hide-scrollbars")
    if not png_path.is_file():
        raise RuntimeError(f"chromium wrote no screenshot to {png_path}")
    return png_path
