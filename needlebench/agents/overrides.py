"""``--set key=value``: overrides of a preset's hyperparameters, typed like its values."""

from __future__ import annotations

from typing import Any, Mapping


def _parse(agent: str, key: str, value: Any, default: Any) -> Any:
    kind = type(default)
    if isinstance(value, str) and kind is not str:
        text = value.strip().lower()
        try:
            if kind is bool:
                if text not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError
                return text in ("true", "1", "yes")
            return kind(text)
        except ValueError:
            raise ValueError(f"{agent}: {key}={value!r} is not of type {kind.__name__}") from None
    if kind is float and type(value) is int:
        return float(value)
    if type(value) is not kind:
        raise ValueError(f"{agent}: {key}={value!r} is not of type {kind.__name__}")
    return value


def typed_overrides(agent: str, defaults: Mapping[str, Any],
                    overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """``overrides`` typed like ``defaults``, without those equal to the default. Unknown keys
    are refused with the list of valid ones."""
    out = {}
    for key, value in (overrides or {}).items():
        if key not in defaults:
            raise ValueError(f"{agent} has no hyperparameter {key!r}; valid: "
                             f"{', '.join(sorted(defaults))}")
        typed = _parse(agent, key, value, defaults[key])
        if typed != defaults[key]:  # the preset's own value changes nothing
            out[key] = typed
    return out


def parse_set(items: list[str]) -> dict[str, str]:
    """``["key=value", ...]`` (the CLI's ``--set``) as a mapping; later keys win."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set expects key=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out
