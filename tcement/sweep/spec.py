"""What a sweep runs: ``--vary`` options or a SWEEP.yaml file turned into a list of cells.

A cell is one config: the base config with one value per varied key applied as a ``--set``
override (keys are those of ``--set``, e.g. ``cement.stiffness`` or ``scene.columns.0.count``).
Every cell is validated here, before anything runs or is written; each problem is one
:class:`SweepError` line naming the option or file, the key and the value.

Value lists::

    KEY=V1,V2,...          YAML scalars, as --set reads them (numbers, true/false, strings)
    KEY=LO:HI:N            N numbers evenly spaced from LO to HI (both included)
    KEY=LO:HI:N:log        N numbers evenly spaced in log(value) (LO, HI > 0)

SWEEP.yaml::

    name: sweep_column            # default: the file's stem
    base: column_breaks_in_three.yaml   # a config path, relative to this file
    set: {simulation.duration: 0.9}     # fixed overrides of every cell (optional)
    vary:
      cement.peak_ratio: [1.01, 1.02, 1.05]
      environment.pendulum.bob_mass: {min: 0.5, max: 20, num: 6, log: true}
    mode: grid                    # grid (Cartesian product) | zip (lists paired) | random
    samples: 20                   # random mode: number of points, and its seed
    seed: 0
    seeds: [0, 1]                 # repeat every cell over these simulation.seed values
    outputs: {video: false, still: true}   # and frames, plots, resolution: [w, h] of the stills
    marks:                        # optional labelled points drawn on phase.png
      column_resists: {cement.peak_ratio: 1.2, environment.pendulum.bob_mass: 5}
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

__all__ = ["SweepError", "SweepSpec", "Cell", "parse_vary", "parse_range", "load_sweep_file", "build_spec",
           "MAX_CELLS", "CELL_CAP", "MODES"]

#: More cells than this need ``--yes`` (``confirm=True`` in the Python API).
CELL_CAP = 256
#: A sweep never has more cells than this.
MAX_CELLS = 100_000
MODES = ("grid", "zip", "random")
_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.([A-Za-z_][A-Za-z0-9_]*|[0-9]{1,9}))*")
_SWEEP_KEYS = {"name", "base", "set", "vary", "mode", "samples", "seed", "seeds", "outputs", "marks"}
_OUTPUT_KEYS = {"video", "still", "frames", "plots", "resolution"}


class SweepError(ValueError):
    """Bad sweep input; ``str(err)`` is one line naming the option or file, the key and the value."""


@dataclass
class Axis:
    """One varied key: its values, and whether they were given as a log range (plots use log axes)."""
    key: str
    values: list
    log: bool = False
    range: tuple | None = None  # (lo, hi) for random mode


@dataclass
class Cell:
    """One config of the sweep: ``values`` (key as written -> value), its resolved config text and hash."""
    index: int
    values: dict
    overrides: list
    config_text: str = ""
    hash: str = ""
    source: str = ""

    @property
    def id(self) -> str:
        return self.hash[:12]


@dataclass
class SweepSpec:
    name: str
    base: str
    axes: list
    mode: str = "grid"
    fixed: list = field(default_factory=list)
    seeds: list | None = None
    samples: int | None = None
    seed: int = 0
    outputs: dict = field(default_factory=lambda: {"video": False, "still": True, "frames": False})
    marks: dict = field(default_factory=dict)
    source: str = "<command line>"
    cells: list = field(default_factory=list)

    @property
    def keys(self) -> list:
        ks = [a.key for a in self.axes]
        if self.seeds is not None and "simulation.seed" not in ks:
            ks.append("simulation.seed")
        return ks

    def log_keys(self) -> set:
        return {a.key for a in self.axes if a.log}

    def resolved(self) -> dict:
        """The sweep as plain data (sweep.resolved.yaml), every cell with its id and values."""
        return {"name": self.name, "base": self.base, "source": self.source, "mode": self.mode,
                "set": list(self.fixed),
                "vary": {a.key: (_plain(a.values)) for a in self.axes},
                "log": sorted(self.log_keys()),
                "seeds": self.seeds, "samples": self.samples, "seed": self.seed,
                "outputs": dict(self.outputs), "marks": {k: dict(v) for k, v in self.marks.items()},
                "cells": [{"id": c.id, "hash": c.hash, **{k: _plain(v) for k, v in c.values.items()}}
                          for c in self.cells]}


def _plain(v):
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _scalar(text: str, where: str):
    try:
        return yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError:
        raise SweepError(f"{where}: cannot read the value {text!r}") from None


def _number(text, where: str, what: str) -> float:
    v = _scalar(text, where) if isinstance(text, str) else text
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise SweepError(f"{where}: {what} must be a finite number, got {text!r}")
    return v


def parse_range(lo, hi, num, log, where: str) -> Axis:
    """Values of ``LO:HI:N[:log]`` (or ``{min, max, num, log}``)."""
    lo_v = _number(lo, where, "the range start")
    hi_v = _number(hi, where, "the range end")
    n = _scalar(num, where) if isinstance(num, str) else num
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SweepError(f"{where}: the number of values must be an integer >= 1, got {num!r}")
    if n > MAX_CELLS:
        raise SweepError(f"{where}: {n} values, more than the {MAX_CELLS} cells a sweep may have")
    if log:
        if lo_v <= 0 or hi_v <= 0:
            raise SweepError(f"{where}: a log range needs a start and an end > 0, got {lo_v!r} and {hi_v!r}")
        vals = np.geomspace(float(lo_v), float(hi_v), n) if n > 1 else np.array([float(lo_v)])
    else:
        vals = np.linspace(float(lo_v), float(hi_v), n) if n > 1 else np.array([float(lo_v)])
    out = [float(f"{v:.12g}") for v in vals]
    if isinstance(lo_v, int) and isinstance(hi_v, int) and all(float(v).is_integer() for v in out):
        out = [int(v) for v in out]
    return Axis(key="", values=out, log=bool(log), range=(float(lo_v), float(hi_v)))


def _check_key(key: str, where: str) -> str:
    key = key.strip()
    if not key or not _KEY.fullmatch(key):
        raise SweepError(f"{where}: bad key {key!r} (expected names and list indices joined by dots, as --set "
                         "takes them, e.g. cement.stiffness or scene.columns.0.count)")
    return key


def parse_vary(text: str) -> Axis:
    """One ``--vary KEY=V1,V2,...`` or ``--vary KEY=LO:HI:N[:log]`` option."""
    where = f"--vary {text}"
    if "=" not in text:
        raise SweepError(f"{where}: expected KEY=V1,V2,... or KEY=LO:HI:N[:log]")
    key, _, rhs = text.partition("=")
    key = _check_key(key, where)
    where = f"--vary {key}"
    if not rhs.strip():
        raise SweepError(f"{where}: the list of values is empty")
    parts = rhs.split(":")
    if "," not in rhs and len(parts) in (3, 4):
        log = False
        if len(parts) == 4:
            if parts[3].strip() != "log":
                raise SweepError(f"{where}: a range is LO:HI:N or LO:HI:N:log, got {rhs!r}")
            log = True
        ax = parse_range(parts[0], parts[1], parts[2], log, where)
        ax.key = key
        return ax
    items = rhs.split(",")
    if any(not s.strip() for s in items):
        raise SweepError(f"{where}: empty value in the list {rhs!r}")
    return Axis(key=key, values=[_scalar(s, where) for s in items])


def _axis_from_yaml(key, spec, where: str) -> Axis:
    key = _check_key(str(key), where)
    w = f"{where}: vary.{key}"
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"{w}: the list of values is empty")
        return Axis(key=key, values=list(spec))
    if isinstance(spec, dict):
        extra = set(spec) - {"min", "max", "num", "log"}
        if extra or not {"min", "max", "num"} <= set(spec):
            raise SweepError(f"{w}: a range is {{min, max, num, log}}, got the keys {sorted(map(str, spec))}")
        log = spec.get("log", False)
        if not isinstance(log, bool):
            raise SweepError(f"{w}: log must be true or false, got {log!r}")
        ax = parse_range(spec["min"], spec["max"], spec["num"], log, w)
        ax.key = key
        return ax
    raise SweepError(f"{w}: expected a list of values or {{min, max, num, log}}, got {spec!r}")


def load_sweep_file(path) -> dict:
    """Read a SWEEP.yaml into the keyword arguments of :func:`build_spec`."""
    p = Path(path)
    src = str(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise SweepError(f"{src}: cannot read: {e}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        raise SweepError(f"{src}{line}: not valid YAML ({getattr(e, 'problem', None) or e})") from None
    if not isinstance(data, dict):
        raise SweepError(f"{src}: a sweep file is a mapping with base: and vary:")
    extra = set(data) - _SWEEP_KEYS
    if extra:
        raise SweepError(f"{src}: unknown key {sorted(map(str, extra))[0]!r} (a sweep file has "
                         f"{', '.join(sorted(_SWEEP_KEYS))})")
    if "base" not in data or not isinstance(data["base"], str) or not data["base"].strip():
        raise SweepError(f"{src}: base: must name the config file to vary")
    base = Path(data["base"])
    if not base.is_absolute():
        base = p.parent / base
    vary = data.get("vary")
    if not isinstance(vary, dict) or not vary:
        raise SweepError(f"{src}: vary: must map at least one key to a list or {{min, max, num, log}}")
    axes = [_axis_from_yaml(k, v, src) for k, v in vary.items()]
    fixed = data.get("set") or {}
    if not isinstance(fixed, dict):
        raise SweepError(f"{src}: set: must map keys to values, got {fixed!r}")
    fixed_list = [f"{_check_key(str(k), src + ': set')}={_yaml_flow(v)}" for k, v in fixed.items()]
    outputs = data.get("outputs") or {}
    if not isinstance(outputs, dict):
        raise SweepError(f"{src}: outputs: must be a mapping (video, still, frames, plots, resolution)")
    marks = data.get("marks") or {}
    if not isinstance(marks, dict) or not all(isinstance(v, dict) for v in marks.values()):
        raise SweepError(f"{src}: marks: must map labels to {{key: value}} points")
    name = data.get("name", re.sub(r"[^A-Za-z0-9_.-]", "_", p.stem) or "sweep")
    return {"base": str(base), "axes": axes, "mode": data.get("mode", "grid"), "fixed": fixed_list,
            "seeds": data.get("seeds"), "samples": data.get("samples"), "seed": data.get("seed", 0),
            "outputs": outputs, "marks": marks, "name": name, "source": src}


def _yaml_flow(v) -> str:
    return yaml.safe_dump(v, default_flow_style=True, width=10**6).strip().removesuffix("...").strip()


def _combine(axes: list, mode: str, samples, seed, where: str) -> list:
    """The list of {key: value} points of the sweep."""
    if mode == "grid":
        n = 1
        for a in axes:
            n *= len(a.values)
            if n > MAX_CELLS:
                raise SweepError(f"{where}: the grid has more than the {MAX_CELLS} cells a sweep may have")
        return [dict(zip([a.key for a in axes], combo)) for combo in itertools.product(*[a.values for a in axes])]
    if mode == "zip":
        lens = {a.key: len(a.values) for a in axes}
        if len(set(lens.values())) > 1:
            raise SweepError(f"{where}: --zip pairs lists of the same length, got "
                             + ", ".join(f"{k}: {n}" for k, n in lens.items()))
        return [dict(zip([a.key for a in axes], combo)) for combo in zip(*[a.values for a in axes])]
    # random: uniform in each range (log-uniform for log ranges), a random item of each list
    if samples is None or isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SweepError(f"{where}: random mode needs --samples N (an integer >= 1), got {samples!r}")
    if samples > MAX_CELLS:
        raise SweepError(f"{where}: --samples {samples} is more than the {MAX_CELLS} cells a sweep may have")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"{where}: --seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng(seed)
    pts = [{} for _ in range(samples)]
    for a in axes:
        if a.range is not None:
            lo, hi = a.range
            if a.log:
                v = np.exp(rng.uniform(math.log(lo), math.log(hi), samples))
            else:
                v = rng.uniform(lo, hi, samples)
            vals = [float(f"{x:.12g}") for x in v]
        else:
            vals = [a.values[int(i)] for i in rng.integers(0, len(a.values), samples)]
        for p, x in zip(pts, vals):
            p[a.key] = x
    return pts


def build_spec(base, axes, mode="grid", fixed=(), seeds=None, samples=None, seed=0, outputs=None, marks=None,
               name=None, source="<command line>", confirm=False) -> SweepSpec:
    """Check everything and make the cells (each validated as a config). Raises SweepError or
    ConfigError (both one line)."""
    from ..config import ConfigError, dump_config, load_config

    where = source
    if mode not in MODES:
        raise SweepError(f"{where}: mode must be one of {', '.join(MODES)}, got {mode!r}")
    if not axes:
        raise SweepError(f"{where}: nothing to vary: give at least one --vary KEY=...")
    keys = [a.key for a in axes]
    dup = {k for k in keys if keys.count(k) > 1}
    if dup:
        raise SweepError(f"{where}: the key {sorted(dup)[0]} is varied twice")
    for a in axes:
        if not a.values:
            raise SweepError(f"{where}: {a.key}: the list of values is empty")
    if seeds is not None:
        if (not isinstance(seeds, list) or not seeds
                or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in seeds)):
            raise SweepError(f"{where}: seeds must be a non-empty list of integers >= 0, got {seeds!r}")
        if "simulation.seed" in keys:
            raise SweepError(f"{where}: simulation.seed is varied and seeds: is given; use one of them")
    out = {"video": False, "still": True, "frames": False}
    for k, v in (outputs or {}).items():
        if k not in _OUTPUT_KEYS:
            raise SweepError(f"{where}: outputs.{k}: unknown (outputs has {', '.join(sorted(_OUTPUT_KEYS))})")
        if k == "resolution":
            if (not isinstance(v, list) or len(v) != 2
                    or any(isinstance(x, bool) or not isinstance(x, int) or not 16 <= x <= 8192 for x in v)):
                raise SweepError(f"{where}: outputs.resolution must be [width, height] in 16..8192 pixels, got {v!r}")
        elif not isinstance(v, bool):
            raise SweepError(f"{where}: outputs.{k} must be true or false, got {v!r}")
        out[k] = v
    points = _combine(axes, mode, samples, seed, where)
    if seeds is not None:
        points = [{**p, "simulation.seed": s} for p in points for s in seeds]
    if len(points) > MAX_CELLS:
        raise SweepError(f"{where}: {len(points)} cells, more than the {MAX_CELLS} a sweep may have")
    if len(points) > CELL_CAP and not confirm:
        raise SweepError(f"{where}: {len(points)} cells is more than {CELL_CAP}; add --yes to run them all")
    marks = dict(marks or {})
    for label, pt in marks.items():
        bad = [k for k in pt if k not in keys]
        if bad:
            raise SweepError(f"{where}: marks.{label}: {bad[0]} is not a varied key")
    # the settings every cell gets: one Taichi thread per worker, the sweep's output choices
    base_set = ["simulation.threads=1", f"output.video={'true' if out['video'] else 'false'}",
                f"output.frames={'true' if out['frames'] else 'false'}"]
    if "plots" in out:
        base_set.append(f"output.plots={'true' if out['plots'] else 'false'}")
    if "resolution" in out:
        base_set.append(f"output.resolution=[{out['resolution'][0]}, {out['resolution'][1]}]")
    fixed = list(fixed or ())
    cells = []
    base_cfg = load_config(base, fixed)  # the base alone: errors name the file and the --set keys
    for i, p in enumerate(points):
        ov = base_set + fixed + [f"{k}={_yaml_flow(v)}" for k, v in p.items()]
        try:
            cfg = load_config(base, ov)
        except ConfigError as e:
            keys_here = ", ".join(f"{k}={_yaml_flow(v)}" for k, v in p.items())
            raise SweepError(f"{e} (cell {i}: {keys_here})") from None
        text = dump_config(cfg)
        h = hashlib.sha256(text.encode() + repr(sorted(out.items())).encode()).hexdigest()
        cells.append(Cell(index=i, values=p, overrides=ov, config_text=text, hash=h, source=cfg._source))
    ids = {}
    for c in cells:
        if c.id in ids:
            raise SweepError(f"{where}: cells {ids[c.id]} and {c.index} are the same config "
                             f"({c.values}); a value is repeated or has no effect")
        ids[c.id] = c.index
    spec = SweepSpec(name=name or base_cfg.name, base=str(base), axes=axes, mode=mode, fixed=fixed, seeds=seeds,
                     samples=samples, seed=seed, outputs=out, marks=marks, source=source, cells=cells)
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", spec.name):
        raise SweepError(f"{where}: name {spec.name!r}: 1-100 letters, digits, '_', '.', '-' (it names a folder)")
    return spec
