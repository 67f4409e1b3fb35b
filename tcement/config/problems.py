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


def config_error(cfg, key: str, message: str) -> ConfigError:
    """A ConfigError about ``key`` (dotted path, list items as [i]) of a loaded config, with its line."""
    src = getattr(cfg, "_source", None) or "<config>"
    lines = getattr(cfg, "_lines", None) or {}
    loc = []
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", key):
        loc.append(int(part[1:-1]) if part.startswith("[") else part)
    line = _line_for(lines, tuple(loc), False)
    where = f"{src}:{line}" if line else src
    over = getattr(cfg, "_overrides", None) or set()
    tag = " [from --set]" if any(o == key or o.startswith((key + ".", key + "[")) or key.startswith((o + ".", o + "["))
                                 for o in over) else ""
    return ConfigError(f"{where}: {key}: {message}{tag}", path=src, key=key, line=line)
