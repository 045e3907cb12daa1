"""Files that may come from strangers (checkpoints, results, records), opened as data only.

Nothing here can execute code from what it reads: JSON is parsed strictly with a size and a
nesting cap; torch files load with ``weights_only=True`` (tensors, numbers, strings and
containers of them; anything else is refused by torch's unpickler before it is built);
``.npz`` archives load without pickles. Every failure is a :class:`ValueError` of one line that
names the file.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import IO, Any

import numpy as np

MAX_JSON_BYTES = 5_000_000  # the results reader's cap, for every JSON file read here
MAX_JSON_DEPTH = 32  # nesting levels, as a results file's
#: A plain name, as results files' names, presets and ids are (the schema's ``$defs/name``).
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")


def _cut(text: str, limit: int = 200) -> str:
    """``text``, its middle cut to keep it under ``limit`` characters (both ends say most)."""
    return text if len(text) <= limit else f"{text[:limit // 2]}...{text[-limit // 2:]}"


def loads(text: str, allow_nan: bool = True) -> Any:
    """Parse JSON; a :class:`ValueError` ``"not valid JSON: ..."`` for bad input.

    Duplicate keys are refused, as is nesting too deep for the parser; ``NaN`` and
    ``Infinity`` become floats or, with ``allow_nan=False``, are refused.
    """
    def pairs(items: list[tuple[str, Any]]) -> dict:
        out: dict = {}
        for key, value in items:
            if key in out:
                shown = key if NAME.fullmatch(key) else json.dumps(_cut(key, 40))
                raise ValueError(f"duplicate key {shown}")
            out[key] = value
        return out

    def constant(name: str) -> float:
        if not allow_nan:
            raise ValueError(f"{name} is not allowed (JSON has no NaN or Infinity)")
        return float(name)

    try:
        return json.loads(text, object_pairs_hook=pairs, parse_constant=constant)
    except RecursionError:
        raise ValueError("not valid JSON: nested too deeply") from None
    except ValueError as exc:  # JSONDecodeError, a duplicate key, an over-long integer
        raise ValueError(f"not valid JSON: {_cut(str(exc))}") from None


def _depth(data: Any) -> int:
    """The nesting depth of parsed JSON (iterative: no input exhausts the stack)."""
    deepest, stack = 0, [(data, 0)]
    while stack:
        obj, depth = stack.pop()
        if isinstance(obj, (dict, list)):
            deepest = max(deepest, depth + 1)
            stack.extend((v, depth + 1) for v in (obj.values() if isinstance(obj, dict) else obj))
    return deepest


def read_json(path: str | os.PathLike) -> Any:
    """A JSON record (``agent.json``, ``run.json``, ``progress.json``): at most
    :data:`MAX_JSON_BYTES`, nested at most :data:`MAX_JSON_DEPTH` levels, strict (no NaN, no
    duplicate keys)."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_JSON_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    if len(raw) > MAX_JSON_BYTES:
        raise ValueError(f"{str(path)!r} is larger than {MAX_JSON_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{str(path)!r} is not UTF-8 text") from None
    try:
        data = loads(text, allow_nan=False)
    except ValueError as exc:
        raise ValueError(f"{str(path)!r} is {exc}") from None
    if _depth(data) > MAX_JSON_DEPTH:
        raise ValueError(f"{str(path)!r} is nested more than {MAX_JSON_DEPTH} levels deep")
    return data


def _refusal(exc: Exception) -> str:
    """The one line that says why a file was refused (torch's weights-only error is long)."""
    text = str(exc)
    found = re.search(r"GLOBAL ([^\s]+)", text)
    if found or "Weights only load failed" in text:
        what = f" ({found.group(1).rstrip('.,')})" if found else ""
        return f"refused: it holds a Python object{what}, not only tensors and plain data"
    first = text.strip().splitlines()[0] if text.strip() else ""
    return f"{type(exc).__name__}: {_cut(first, 200)}"


def _numpy_globals() -> list:
    """What torch's weights-only unpickler needs to build numpy arrays and scalars of numbers
    (nothing else: an object array's items still pass the same unpickler)."""
    multiarray = (np._core if hasattr(np, "_core") else np.core).multiarray
    numbers = {type(np.dtype(t)) for t in (np.uint32, np.int64, np.float32, np.float64, np.bool_)}
    return [multiarray._reconstruct, multiarray.scalar, np.ndarray, np.dtype, *numbers]


def load_torch(source: str | os.PathLike | IO[bytes], device: Any = None, *,
               name: str | None = None, numpy_arrays: bool = False) -> Any:
    """A torch file of tensors and plain data (``weights_only=True``), or one line naming it
    (``name``, for an open file). ``numpy_arrays`` also admits numpy arrays and scalars of
    numbers (found in checkpoints written before every number was stored plain)."""
    import torch

    label = name or str(source)
    if not hasattr(source, "read") and not Path(source).is_file():
        raise ValueError(f"cannot load {label!r}: no such file")
    try:
        if numpy_arrays:
            with torch.serialization.safe_globals(_numpy_globals()):
                return torch.load(source, map_location=device, weights_only=True)
        return torch.load(source, map_location=device, weights_only=True)
    except Exception as exc:  # refused, truncated or foreign: one clear line
        raise ValueError(f"cannot load {label!r}: {_refusal(exc)}") from None


def load_npz(path: str | os.PathLike, keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` archive (``keys``: only those present of them), never pickles."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            names = [k for k in data.files if keys is None or k in keys]
            return {k: data[k] for k in names}
    except Exception as exc:  # an object array, a truncated or foreign file: one clear line
        raise ValueError(f"cannot load {str(path)!r}: {_refusal(exc)}") from None
