"""Scene configuration: the pydantic schema of a ``tcement`` YAML file, loading, ``--set``
overrides, and one-line errors.

Layout (every section is optional; unknown keys are rejected everywhere)::

    name: column_breaks_in_three      # default: the file's stem
    description: ...
    scene:        atoms placed one by one, columns, walls, piles (generators in tcement.scenes)
    cement:       the instantaneous cement set (+ region overrides to weaken / reinforce)
    environment:  gravity, medium, ground, friction, foundations, pendulum, ceiling, collisions
    simulation:   dt, duration, steps_per_launch, precision, arch, threads, seed, settle_time
    output:       fps, resolution, camera, style, frames, video

Units are SI (m, kg, s, N/m, N*s/m) unless a field says otherwise (angles are in degrees);
each field's description states its unit. ``load_config(path, overrides=["a.b=1"])`` returns a
validated :class:`Config`; every problem raises :class:`ConfigError` (a ``ValueError``) whose
message is one line naming the file, the YAML line where known, the dotted key path, the bad
value and what is allowed. Scenes and runs too big to be meant are refused before anything is
built (MAX_MASSES masses, MAX_ATOMS atoms, MAX_FRAMES frames, MAX_STEPS time steps; coordinates within
MAX_COORDINATE).

Modules: :mod:`.guards` (reading YAML text safely), :mod:`.schema` (the pydantic models, limits),
:mod:`.errors` (ConfigError and message formatting); this module loads, overrides and dumps.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from .errors import _allowed, _fmt_path, _key_loc, _model_at, format_validation_error  # noqa: F401
from .problems import ConfigError, _line_for, _short, config_error  # noqa: F401
from .guards import (MAX_CONFIG_BYTES, _MAX_DEPTH, _MAX_NODES, _check_nesting, _check_tree,  # noqa: F401
                     _load_checked, _Loader, _yaml_problem, key_lines, load_yaml_text)
from .schema import (ATOM_TYPES, MAX_ATOMS, MAX_COORDINATE, MAX_FRAMES, MAX_HELIX_MASSES,  # noqa: F401
                     MAX_MASSES, MAX_STEPS, MAX_SUBSTEPS, _CATALOG_MASSES, AtomSpec, BlockSpec, Bool, CameraSpec,
                     CementLaw, CementOverride, CementSpec, CollisionSpec, ColumnSpec, Config, EnvironmentSpec,
                     FoundationSpec, FrictionSpec, GroundSpec, Int, MeshSpec, Num, OutputSpec, PendulumSpec, PileSpec, Pos3,
                     RegionSpec, SceneSpec, SimulationSpec, Vec3, WallSpec, _boolean, _bounded3, _f, _integer,
                     _number, _Spec, atom_mass_count, check_limits, run_length)

__all__ = ["Config", "ConfigError", "load_config", "parse_config", "apply_overrides", "parse_override",
           "dump_config", "AtomSpec", "CementSpec", "RegionSpec", "ColumnSpec", "WallSpec", "PileSpec",
           "BlockSpec", "MeshSpec", "SceneSpec", "EnvironmentSpec", "SimulationSpec", "OutputSpec", "key_lines",
           "MAX_CONFIG_BYTES", "MAX_MASSES", "MAX_ATOMS", "MAX_FRAMES", "MAX_STEPS", "MAX_SUBSTEPS", "MAX_HELIX_MASSES",
           "MAX_COORDINATE"]


# --------------------------------------------------------------------------- overrides
def parse_override(text: str) -> tuple[list, Any]:
    """``"simulation.dt=1e-4"`` -> (["simulation", "dt"], 0.0001). The value is a YAML scalar
    (or flow list/mapping: ``output.resolution=[640, 360]``); list items by index: ``scene.columns.0.count=5``."""
    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"--set {_short(text)}: expected key.path=value")
    key, _, raw = text.partition("=")
    key = key.strip()
    if not key or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.([A-Za-z_][A-Za-z0-9_]*|[0-9]{1,9}))*", key):
        raise ConfigError(f"--set {_short(text)}: bad key path {_short(key)} (expected names and list indices "
                          "joined by dots, e.g. simulation.duration or scene.columns.0.count)")
    value = None
    if raw.strip():
        try:
            value = _load_checked(raw)
        except ConfigError as e:
            raise ConfigError(f"--set {key}: the value {_short(raw)}: {e}") from None
        except yaml.YAMLError as e:
            raise ConfigError(f"--set {key}: cannot parse value {_short(raw)}: {_yaml_problem(e)[0]}") from None
        except RecursionError:
            raise ConfigError(f"--set {key}: the value {_short(raw)} is nested too deeply") from None
    parts: list = [int(p) if p.isdigit() else p for p in key.split(".")]
    return parts, value


def apply_overrides(data: dict, overrides) -> tuple[dict, dict]:
    """Apply ``key.path=value`` strings to the raw config dict (in place). Returns (data, paths):
    each key path set (``scene.blocks[0].position``) -> the ``--set`` text that set it."""
    paths = {}
    for text in overrides or ():
        parts, value = parse_override(text)
        node = data
        for i, p in enumerate(parts[:-1]):
            nxt = parts[i + 1]
            if isinstance(p, int):
                if not isinstance(node, list) or p >= len(node):
                    raise ConfigError(f"--set {_short(text)}: {_fmt_path(parts[:i + 1])} does not exist")
                node = node[p]
            else:
                if not isinstance(node, dict):
                    raise ConfigError(f"--set {_short(text)}: {_fmt_path(parts[:i])} is not a mapping")
                if node.get(p) is None:
                    node[p] = [] if isinstance(nxt, int) else {}
                node = node[p]
        last = parts[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise ConfigError(f"--set {_short(text)}: {_fmt_path(parts)} does not exist")
            node[last] = value
        else:
            if not isinstance(node, dict):
                raise ConfigError(f"--set {_short(text)}: {_fmt_path(parts[:-1])} is not a mapping")
            node[last] = value
        paths[_fmt_path(parts)] = text.strip()
    return data, paths


# --------------------------------------------------------------------------- loading
def parse_config(data, source: str = "<config>", lines: dict | None = None, overrides=()) -> Config:
    """Validate plain data (a dict from YAML) into a :class:`Config`."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of sections (scene, cement, "
                          f"environment, simulation, output), got {type(data).__name__}", path=source)
    data = dict(data)
    data, opaths = apply_overrides(data, overrides)
    _renamed_keys(data, source, lines or {}, opaths)
    try:
        cfg = Config.model_validate(data)
    except ValidationError as e:
        raise ConfigError(format_validation_error(e, source, lines or {}, opaths, data), path=source) from None
    cfg._source = source
    cfg._lines = lines or {}
    cfg._overrides = dict(opaths)
    check_limits(cfg)
    if cfg.name is None:
        stem = Path(source).stem if source and not source.startswith("<") else "scene"
        cfg.name = re.sub(r"[^A-Za-z0-9_.-]", "_", stem) or "scene"
    return cfg


#: Keys that were renamed: (section, old name) -> new name. The old one is read as the new one,
#: with a one-line deprecation note; both at once is an error.
RENAMED_KEYS = {("simulation", "substeps"): "steps_per_launch"}


def _renamed_keys(data: dict, source: str, lines: dict, opaths: dict) -> None:
    from ..launch import TcementDeprecationWarning

    for (section, old), new in RENAMED_KEYS.items():
        sec = data.get(section)
        if not isinstance(sec, dict) or old not in sec:
            continue
        key = f"{section}.{old}"
        line = lines.get((section, old, "<key>"), lines.get((section, old)))
        where = f"--set {opaths[key]}" if key in opaths else (f"{source}:{line}" if line else source)
        if new in sec:
            raise ConfigError(f"{where}: {key} is the old name of {section}.{new}; give only {section}.{new}",
                              path=source)
        sec = dict(sec)
        sec[new] = sec.pop(old)
        data[section] = sec
        for tail in ((), ("<key>",)):  # errors about the value point at the old key's line
            if (section, old) + tail in lines:
                lines.setdefault((section, new) + tail, lines[(section, old) + tail])
        if key in opaths:
            opaths.setdefault(f"{section}.{new}", opaths[key])
        warnings.warn(f"{where}: {key} is now called {section}.{new} (time steps fused into one kernel launch); "
                      "the old name still works for now", TcementDeprecationWarning, stacklevel=2)


def load_config(path, overrides=()) -> Config:
    """Read, override and validate a YAML config. ``overrides``: ``["simulation.duration=0.5", ...]``.

    Raises :class:`ConfigError` (one line) for a missing file, bad YAML or a bad value."""
    p = Path(path)
    src = str(path)
    if not p.exists():
        raise ConfigError(f"{src}: no such file", path=src)
    if not p.is_file():
        raise ConfigError(f"{src}: not a file", path=src)
    size = p.stat().st_size
    if size > MAX_CONFIG_BYTES:
        raise ConfigError(f"{src}: the file is {size} bytes, more than the {MAX_CONFIG_BYTES} allowed", path=src)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{src}: not UTF-8 text ({e.reason} at byte {e.start})", path=src) from None
    except OSError as e:
        raise ConfigError(f"{src}: cannot read: {e.strerror}", path=src) from None
    data = load_yaml_text(text, src)
    return parse_config(data, src, key_lines(text), overrides)


def dump_config(cfg: Config, extra: dict | None = None) -> str:
    """The resolved config as YAML (every default written out), with ``extra`` keys first as comments."""
    data = cfg.model_dump(mode="json")
    head = ""
    for k, v in (extra or {}).items():
        head += f"# {k}: {v}\n"
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
