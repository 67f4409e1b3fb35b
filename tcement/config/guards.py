"""Reading config YAML text safely: size, nesting-depth and node-count guards (no "billion
laughs"), a loader that reads ``1e-4`` as a float and reports unreadable scalars at their line,
and :func:`key_lines` (key path -> YAML line, for error messages)."""

from __future__ import annotations

import re

import yaml

from .problems import ConfigError, _short

__all__ = ["MAX_CONFIG_BYTES", "key_lines", "load_yaml_text"]

#: Config files larger than this are refused (a scene description is a few kB).
MAX_CONFIG_BYTES = 1_000_000
#: YAML nesting / alias limits (refuse "billion laughs" style documents).
_MAX_DEPTH = 32
_MAX_NODES = 50_000


# --------------------------------------------------------------------------- YAML
class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-4`` (no dot) as a float, like YAML 1.2 does, and reports a
    scalar it cannot convert (``!!float x``, a 5000-digit integer, ``2001-13-45``) as a YAML error
    at its line instead of a bare ValueError."""

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep=deep)
        except yaml.YAMLError:
            raise
        except (ValueError, TypeError, AttributeError, OverflowError, IndexError, KeyError) as e:
            tag = node.tag.rsplit(":", 1)[-1] if isinstance(node.tag, str) else "value"
            value = node.value if isinstance(node, yaml.ScalarNode) else f"<{type(node).__name__}>"
            digits = sum(ch.isdigit() for ch in value) if isinstance(value, str) else 0
            if tag == "int" and digits > 4000:
                why = f"an integer of {digits} digits is far too long"
            else:
                why = " ".join(str(e).split()) or type(e).__name__
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read the {tag} {_short(value)}: {why}", node.start_mark) from None


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def _check_tree(node, depth=0, count=None) -> None:
    """Refuse documents that are too deep or expand to too many nodes (alias bombs)."""
    count = [0] if count is None else count
    count[0] += 1
    if count[0] > _MAX_NODES:
        raise ConfigError(f"the document has more than {_MAX_NODES} YAML nodes (aliases expanded)")
    if depth > _MAX_DEPTH:
        raise ConfigError(f"the document is nested deeper than {_MAX_DEPTH} levels")
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            _check_tree(k, depth + 1, count)
            _check_tree(v, depth + 1, count)
    elif isinstance(node, yaml.SequenceNode):
        for v in node.value:
            _check_tree(v, depth + 1, count)


def _check_nesting(text: str) -> None:
    """Refuse a document nested far deeper than ``_MAX_DEPTH`` from its event stream (the parser
    is iterative: such a document never reaches the recursive composer)."""
    depth = 0
    for ev in yaml.parse(text, Loader=_Loader):
        if isinstance(ev, yaml.CollectionStartEvent):
            depth += 1
            if depth > _MAX_DEPTH + 1:
                raise ConfigError(f"the document is nested deeper than {_MAX_DEPTH} levels")
        elif isinstance(ev, yaml.CollectionEndEvent):
            depth -= 1


def _flat_entries(node, seen) -> list:
    """The (key node, value node) pairs of a mapping as YAML's merge key ``<<`` makes them: its own
    keys first, then those of the merged mappings (an alias to an anchor, or a list of them;
    earlier ones win), so a merged key is found at its line inside the anchor."""
    seen = seen | {id(node)}
    own, merged = [], []
    for k, v in node.value:
        if isinstance(k, yaml.ScalarNode) and k.tag == "tag:yaml.org,2002:merge":
            merged.extend(v.value if isinstance(v, yaml.SequenceNode) else [v])
        else:
            own.append((k, v))
    names = {k.value for k, _ in own if isinstance(k, yaml.ScalarNode)}
    for m in merged:
        if isinstance(m, yaml.MappingNode) and id(m) not in seen:
            for k, v in _flat_entries(m, seen):
                if not (isinstance(k, yaml.ScalarNode) and k.value in names):
                    own.append((k, v))
                    names.add(k.value)
    return own


def key_lines(text: str) -> dict:
    """Map key paths (tuples of str / int) to 1-based YAML line numbers, from ``yaml.compose``.

    ``path`` gives the line of the value; ``path + ("<key>",)`` the line of the key itself. A key
    that a merge (``<<: *anchor``) brings in has the line where the anchor's mapping writes it.
    """
    out: dict = {}
    try:
        root = yaml.compose(text, Loader=_Loader)
    except yaml.YAMLError:
        return out

    def walk(node, path, seen):
        if id(node) in seen:
            return
        seen = seen | {id(node)}
        out.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            for k, v in _flat_entries(node, frozenset()):
                key = k.value if isinstance(k, yaml.ScalarNode) else str(k.value)
                out.setdefault(path + (key, "<key>"), k.start_mark.line + 1)
                walk(v, path + (key,), seen)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                walk(v, path + (i,), seen)

    if root is not None:
        walk(root, (), frozenset())
    return out


def _yaml_problem(err: yaml.YAMLError) -> tuple[str, int | None]:
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    line = mark.line + 1 if mark is not None else None
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    ctx = getattr(err, "context", None)
    msg = f"invalid YAML: {problem}" + (f" ({ctx})" if ctx else "")
    return " ".join(msg.split()), line


def _load_checked(text: str):
    """yaml.load after the nesting, node-count and alias checks (ConfigError / YAMLError)."""
    _check_nesting(text)
    node = yaml.compose(text, Loader=_Loader)
    if node is not None:
        _check_tree(node)
    return yaml.load(text, Loader=_Loader)


def load_yaml_text(text: str, source: str = "<string>"):
    """Parse YAML text into plain Python data (ConfigError on bad YAML)."""
    if len(text.encode("utf-8", "replace")) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{source}: the file is larger than {MAX_CONFIG_BYTES} bytes; "
                          "a scene config is a few kB", path=source)
    try:
        data = _load_checked(text)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}", path=source) from None
    except yaml.YAMLError as e:
        msg, line = _yaml_problem(e)
        where = f"{source}:{line}" if line else source
        raise ConfigError(f"{where}: {msg}", path=source, line=line) from None
    except RecursionError:
        raise ConfigError(f"{source}: the document is nested too deeply", path=source) from None
    return {} if data is None else data
