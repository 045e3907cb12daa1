"""Markdown helpers: tables, docstring sections, and reST markup turned into Markdown."""

from __future__ import annotations

import inspect
import re


def rst(text: str) -> str:
    """A docstring's reST/Sphinx markup as Markdown: roles and ````literals```` become code
    (as ``docs/griffe_rst.py`` does for the API reference); a literal broken over lines is
    joined."""
    text = re.sub(r":(?:py:)?\w+:`(~?)([^`]+)`",
                  lambda m: f"`{m.group(2).split('.')[-1] if m.group(1) else m.group(2)}`", text)
    return re.sub(r"``(.+?)``", lambda m: f"`{' '.join(m.group(1).split())}`", text, flags=re.S)


def doc_sections(obj) -> dict[str, str]:
    """A docstring's ``## Title`` sections, as Markdown."""
    out, title = {}, ""
    for line in inspect.getdoc(obj).splitlines():
        if line.startswith("## "):
            title = line[3:].strip()
            out[title] = ""
        elif title:
            out[title] += line + "\n"
    return {k: rst(v).strip() for k, v in out.items()}


def rst_table(doc: str) -> dict[str, str]:
    """name -> description of the reST simple table in a docstring (first column: the name;
    further columns after the second are added as ``header value mm``)."""
    lines = doc.splitlines()
    borders = [i for i, line in enumerate(lines) if line.strip() and set(line) <= {"=", " "}]
    if len(borders) < 2:
        return {}
    spans = [(m.start(), m.end()) for m in re.finditer(r"=+", lines[borders[0]])]
    starts = [a for a, _ in spans] + [10_000]
    header = None
    first, last = borders[0] + 1, borders[-1]
    if len(borders) == 3:
        header = [lines[first][a:b].strip() for a, b in zip(starts, starts[1:])]
        first = borders[1] + 1
    rows: dict[str, list[str]] = {}
    name = None
    for line in lines[first:last]:
        parts = [line[a:b].strip() for a, b in zip(starts, starts[1:])]
        if parts[0]:
            name = parts[0]
            rows[name] = parts[1:]
        elif name:
            rows[name] = [f"{old} {new}".strip() for old, new in zip(rows[name], parts[1:])]
    out = {}
    for name, parts in rows.items():
        extra = [f"{header[i + 1]} {p} mm" for i, p in enumerate(parts[1:], 1) if p] \
            if header else []
        out[name] = parts[0] + (f" ({', '.join(extra)})" if extra else "")
    return out


def cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def md_table(headers: list[str], rows: list[list]) -> str:
    lines = [f"| {' | '.join(headers)} |", "|" + "---|" * len(headers)]
    lines += [f"| {' | '.join(cell(c) for c in row)} |" for row in rows]
    return "\n".join(lines)


def code(value) -> str:
    return f"`{value!r}`" if not isinstance(value, str) else f'`"{value}"`'


def fill(text: str, markers: dict, values: dict) -> str:
    """A hand-written page with its ``<!-- gen:NAME -->`` markers and ``{{ name }}`` values
    filled (an unknown name is an error: no page is built with a hole)."""
    def marker(m: re.Match) -> str:
        if m.group(1) not in markers:
            raise KeyError(f"no generator for <!-- gen:{m.group(1)} -->")
        return markers[m.group(1)]()

    def value(m: re.Match) -> str:
        if m.group(1) not in values:
            raise KeyError(f"no value {{{{ {m.group(1)} }}}}")
        return str(values[m.group(1)])

    text = re.sub(r"<!-- gen:([\w-]+) -->", marker, text)
    return re.sub(r"\{\{ *([\w.-]+) *\}\}", value, text)
