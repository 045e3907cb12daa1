"""``docs/gen_pages.py`` run without mkdocs: what it writes, and its functions."""

from __future__ import annotations

import importlib.util
import io
import runpy
import sys
import types
from pathlib import Path

import pytest

GEN_PAGES = Path(__file__).resolve().parents[1] / "docs" / "gen_pages.py"


class _File(io.StringIO):
    def __init__(self, written: dict, path: str, binary: bool) -> None:
        super().__init__()
        self.written, self.path, self.binary, self.data = written, path, binary, b""

    def write(self, data):  # text or bytes, as the page is opened
        if self.binary:
            self.data += data
            return len(data)
        return super().write(data)

    def __exit__(self, *exc) -> None:
        self.written[self.path] = self.data if self.binary else self.getvalue()


def generate(monkeypatch: pytest.MonkeyPatch) -> tuple[dict[str, str | bytes], dict]:
    """(every page ``gen_pages.py`` writes, by path; its namespace), ``mkdocs_gen_files``
    replaced by a stand-in that keeps the pages in memory."""
    written: dict[str, str | bytes] = {}
    stand_in = types.ModuleType("mkdocs_gen_files")
    stand_in.open = lambda path, mode="r": _File(written, path, "b" in mode)
    files = types.SimpleNamespace(get_file_from_path=lambda path: types.SimpleNamespace())
    editor = types.SimpleNamespace(files=files)  # where the nav file is marked excluded
    stand_in.FilesEditor = types.SimpleNamespace(current=lambda: editor)
    if importlib.util.find_spec("mkdocs") is None:  # the tests' install has no docs extras
        files_module = types.ModuleType("mkdocs.structure.files")
        files_module.InclusionLevel = types.SimpleNamespace(EXCLUDED="excluded")
        for name in ("mkdocs", "mkdocs.structure"):
            monkeypatch.setitem(sys.modules, name, types.ModuleType(name))
        monkeypatch.setitem(sys.modules, "mkdocs.structure.files", files_module)
    monkeypatch.setitem(sys.modules, "mkdocs_gen_files", stand_in)
    return written, runpy.run_path(str(GEN_PAGES))
