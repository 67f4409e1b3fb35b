"""A problem with a loaded config: :class:`ConfigError`, one line ``file:line: key.path: problem``
(:func:`config_error` finds the key's line). No pydantic here, so the schema imports it freely."""

from __future__ import annotations

import re

__all__ = ["ConfigError", "config_error"]


class ConfigError(ValueError):
    """A config problem; ``str(err)`` is one line: ``file:line: key.path: problem``."""

    def __init__(self, message: str, path: str | None = None, key: str | None = None,
                 line: int | None = None):
        super().__init__(message)
        self.path = path
        self.key = key
        self.line = line


def _short(v) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _line_for(lines: dict, loc, extra_key: bool) -> int | None:
    key = tuple(loc)
    if extra_key and key + ("<key>",) in lines:
        return lines[key + ("<key>",)]
    while key:
        if key in lines:
            return lines[key]
        key = key[:-1]
    return None


def _override_of(path: str, overridden):
    """The ``--set`` path that gave the value at ``path`` (the same key or one above it), else None."""
    for o in overridden:
        if path == o or path.startswith((o + ".", o + "[")):
            return o
    return None


def _set_text(o: str, overridden) -> str:
    """How the user wrote the ``--set`` of path ``o`` (``simulation.dt=0.5``; the path alone when
    the text is not known)."""
    text = overridden.get(o) if isinstance(overridden, dict) else None
    if not text:
        return o
    text = " ".join(str(text).split())
    return text if len(text) <= 80 else text[:77] + "..."


def _from_set(text: str, path: str, over: str, overridden) -> str:
    """``path: problem`` -> ``--set KEY=VALUE: problem`` (``--set KEY=VALUE: path: problem`` for a
    key inside the value given)."""
    head = f"--set {_set_text(over, overridden)}"
    if path == over and text.startswith(path + ": "):
        return f"{head}: {text[len(path) + 2:]}"
    return f"{head}: {text}"


def config_error(cfg, key: str, message: str) -> ConfigError:
    """A ConfigError about ``key`` (dotted path, list items as [i]) of a loaded config, with its
    line; a key whose value came from ``--set`` is named as ``--set KEY=VALUE``, with no line."""
    src = getattr(cfg, "_source", None) or "<config>"
    lines = getattr(cfg, "_lines", None) or {}
    loc = []
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", key):
        loc.append(int(part[1:-1]) if part.startswith("[") else part)
    over = getattr(cfg, "_overrides", None) or {}
    o = _override_of(key, over)
    if o is not None:
        return ConfigError(f"{src}: {_from_set(f'{key}: {message}', key, o, over)}", path=src, key=key)
    line = _line_for(lines, tuple(loc), False)
    where = f"{src}:{line}" if line else src
    tag = " [from --set]" if any(o.startswith((key + ".", key + "[")) for o in over) else ""
    return ConfigError(f"{where}: {key}: {message}{tag}", path=src, key=key, line=line)
