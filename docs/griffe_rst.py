"""A griffe extension for the API reference: the docstrings' reST (Sphinx roles such as
``:func:`~a.b.f```, double-backtick literals) shown as Markdown code, so the pages read cleanly.
The code's docstrings are unchanged."""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?\w+:`(~?)([^`]+)`")


def markdown(text: str) -> str:
    text = ROLE.sub(lambda m: f"`{m.group(2).split('.')[-1] if m.group(1) else m.group(2)}`",
                    text)
    # A literal broken over lines is joined (Markdown code spans do not survive the break).
    return re.sub(r"``(.+?)``", lambda m: f"`{' '.join(m.group(1).split())}`", text, flags=re.S)


class RstRoles(griffe.Extension):
    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value)
