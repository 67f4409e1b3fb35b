"""The one-line messages made from pydantic's validation errors (``file:line: key.path: problem``),
with the allowed values and close matches read from the schema. Problems found by checks on a
loaded config are :mod:`.problems`."""

from __future__ import annotations

import re

from pydantic import BaseModel, ValidationError

from .problems import _from_set, _line_for, _override_of, _short

__all__ = ["format_validation_error"]


def _fmt_path(loc) -> str:
    out = ""
    for p in loc:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out or "<top level>"


def _model_at(loc):
    """The pydantic model class reached by following ``loc`` from Config (or None)."""
    import typing

    from .schema import Config

    cls = Config
    for p in loc:
        if isinstance(p, int):
            continue
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)) or p not in cls.model_fields:
            return None
        ann = cls.model_fields[p].annotation
        nxt = None
        stack = [ann]
        while stack:
            a = stack.pop()
            if isinstance(a, type) and issubclass(a, BaseModel):
                nxt = a
                break
            stack.extend(typing.get_args(a))
        cls = nxt
        if cls is None:
            return None
    return cls


def _allowed(loc, err) -> str:
    t = err.get("type", "")
    ctx = err.get("ctx") or {}
    if t == "extra_forbidden":
        cls = _model_at(loc[:-1])
        if cls is not None:
            return "allowed keys: " + ", ".join(cls.model_fields)
        return ""
    if t == "literal_error" and "expected" in ctx and _literal_values(loc) is not None:
        return f"allowed: {ctx['expected']}"  # (a field that also takes other types: its description)
    key = tuple(loc)
    while key and isinstance(key[-1], int):  # an item of a list or vector: the field's description
        key = key[:-1]
    cls = _model_at(key[:-1]) if key else None
    field = key[-1] if key else None
    if cls is not None and isinstance(field, str) and field in cls.model_fields:
        d = cls.model_fields[field].description
        if d:
            return f"expected {d}"
    return ""


def _literal_values(loc) -> tuple | None:
    """The values of the field at ``loc`` when its type is one ``Literal[...]``, or one that may
    also be None (``Optional[Literal[...]]``, None meaning a default) (else None)."""
    import types
    import typing

    key = tuple(loc)
    cls = _model_at(key[:-1]) if key else None
    if cls is None or not isinstance(key[-1], str) or key[-1] not in cls.model_fields:
        return None
    ann = cls.model_fields[key[-1]].annotation
    if typing.get_origin(ann) in (typing.Union, types.UnionType):
        rest = [a for a in typing.get_args(ann) if a is not type(None)]
        ann = rest[0] if len(rest) == 1 else ann
    if typing.get_origin(ann) is typing.Literal:
        return typing.get_args(ann)
    return None


def _did_you_mean(loc, got) -> str:
    """``; did you mean 'cube'?`` for a string close to one allowed value of a Literal field."""
    values = _literal_values(loc)
    if not values or not isinstance(got, str):
        return ""
    return _closest(got, [str(v) for v in values], 0.75)


def _did_you_mean_key(loc) -> str:
    """``; did you mean 'duration'?`` for an unknown key close to a key of its section."""
    cls = _model_at(loc[:-1]) if loc else None
    if cls is None or not isinstance(loc[-1], str):
        return ""
    return _closest(loc[-1], list(cls.model_fields), 0.6)


def _closest(got: str, names: list, cutoff: float) -> str:
    import difflib

    close = difflib.get_close_matches(got, names, n=1, cutoff=cutoff)
    return f"; did you mean {close[0]!r}?" if close else ""


def _key_loc(loc, data) -> tuple:
    """``loc`` of a pydantic error without the union branch / function names pydantic puts in it
    (``function-after[...]``, ``tuple[...]``, ``'x'``): an entry is kept when it is a key (or
    index) of the data at that point, or looks like a key."""
    out = []
    node = data
    for p in loc:
        if isinstance(node, dict) and isinstance(p, (str, int)) and p in node:
            out.append(p)
            node = node[p]
        elif isinstance(node, (list, tuple)) and isinstance(p, int) and 0 <= p < len(node):
            out.append(p)
            node = node[p]
        elif isinstance(p, int) or not re.search(r"[\[\]()'-]", str(p)):
            out.append(p)
            node = None
    return tuple(out)


def format_validation_error(exc: ValidationError, source: str, lines: dict, overridden=(), data=None) -> str:
    errs = exc.errors(include_url=False)
    msgs = []
    seen = set()
    first_line = None
    # A value of a union field (a name or a vector) that is not a name is reported by its other
    # branch: a list of the wrong length is not "an unknown value".
    def other_branch(e):
        loc = _key_loc(tuple(e.get("loc", ())), data)
        return (e.get("type") == "literal_error" and not isinstance(e.get("input"), str)
                and _literal_values(loc) is None)

    errs = [e for e in errs if not other_branch(e)] or errs
    for e in errs:
        loc = _key_loc(tuple(e.get("loc", ())), data)
        t = e.get("type", "")
        short_list = t == "missing" and loc and isinstance(loc[-1], int)  # a short list for a fixed-length tuple
        path = _fmt_path(loc[:-1] if short_list else loc)
        if path in seen:
            continue
        seen.add(path)
        msg = e.get("msg", "invalid")
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        line = _line_for(lines, loc, t == "extra_forbidden")
        over = _override_of(path, overridden)
        if over is not None:  # the value came from the command line, not from a line of the file
            line = None
        if first_line is None:
            first_line = line
        if t == "extra_forbidden":
            text = f"{path}: unknown key {_short(str(loc[-1]) if loc else '?')}"
        elif short_list:
            text = f"{path}: too few items, item {loc[-1]} is missing"
        elif t == "missing":
            text = f"{path}: required key missing"
        elif t == "literal_error":  # pydantic's message is the allowed list: said once, after the value
            text = f"{path}: unknown value {_short(e.get('input'))}"
        elif t == "value_error" and isinstance(e.get("input"), dict):
            text = f"{path}: {msg}"  # a check across a section's keys: its message names the values
        elif re.search(r"\bgot\b", msg):  # our validators' messages name the bad value already
            text = f"{path}: {msg}"
        else:
            text = f"{path}: {msg} (got {_short(e.get('input'))})"
        allowed = "" if t == "value_error" and isinstance(e.get("input"), dict) else _allowed(loc, e)
        if allowed and t != "missing":
            text += f"; {allowed}"
        if t == "literal_error":
            text += _did_you_mean(loc, e.get("input"))
        elif t == "extra_forbidden":
            text += _did_you_mean_key(loc)
        if over is not None:
            text = _from_set(text, path, over, overridden)
        elif any(o.startswith((path + ".", path + "[")) for o in overridden):
            text += " [from --set]"  # a check across keys of the file and of the command line
        msgs.append((line, text, path))
    line, text, _ = msgs[0]
    where = f"{source}:{line}" if line else source
    more = ""
    if len(msgs) > 1:
        rest = ", ".join(p for _, _, p in msgs[1:4])
        more = f" (and {len(msgs) - 1} more: {rest}{', ...' if len(msgs) > 4 else ''})"
    return f"{where}: {text}{more}"
