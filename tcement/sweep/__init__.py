"""Parameter sweeps on Dask distributed: ``tcement sweep`` and ``tc.sweep(...)``.

``tc.sweep("configs/column_breaks_in_three.yaml", vary={"cement.peak_ratio": [1.01, 1.05],
"environment.pendulum.bob_mass": "1:10:4:log"})`` runs every cell (a ``tcement run`` of the
config with those ``--set`` values) on a local Dask cluster, writes ``renders/sweeps/<name>/``
and returns the results as a pandas DataFrame (the rows of results.csv). Modules: spec (cells
from --vary / SWEEP.yaml), cells (one cell on a worker), cluster (the local cluster on loopback,
or a running scheduler), tls (certificates for a tls:// scheduler), certs (making them), engine
(submitting, collecting, resuming), results (the table), plots (phase.png, contact_sheet.png),
command (the CLI).

This module is callable: ``tcement.sweep(...)`` is :func:`sweep`.
"""

from __future__ import annotations

import sys
import types
from pathlib import Path

from .cluster import DEFAULT_DASHBOARD
from .spec import CELL_CAP, SweepError  # noqa: F401

__all__ = ["sweep", "SweepError", "CELL_CAP"]


def _axis(key, v):
    from .spec import _axis_from_yaml, parse_vary

    if isinstance(v, str):
        return parse_vary(f"{key}={v}")
    return _axis_from_yaml(key, v, "vary")


def sweep(config, vary=None, mode: str = "grid", client=None, out=None, *, set=(), seeds=None, samples=None,
          seed: int = 0, outputs=None, marks=None, name=None, workers=None, scheduler=None, cell_timeout=None,
          retry_failed: bool = False, confirm: bool = False, progress: bool | None = False, log=None,
          security=None, dashboard=DEFAULT_DASHBOARD):
    """Run a sweep and return its results (``pandas.DataFrame``, the same as results.csv).

    config: a config path, or a SWEEP.yaml (then ``vary`` may be omitted). vary: {key: list of
    values | {"min", "max", "num", "log"} | "LO:HI:N[:log]" | "V1,V2"}. mode: grid | zip |
    random (``samples`` points drawn with ``seed``). client: a ``distributed.Client`` to use
    (default: a LocalCluster on loopback of ``workers`` single-threaded processes, its dashboard
    on ``dashboard``, None for none; or ``scheduler``, "tls://HOST:PORT", with ``security``, a
    ``distributed.Security`` holding this client's certificate, else Dask's config). out:
    the sweep folder (default ``renders/sweeps/<name>/``). set: fixed ``key=value`` overrides of
    every cell. cell_timeout: seconds per cell. confirm: allow more than CELL_CAP cells. Raises
    SweepError / ConfigError (one line) before anything is written."""
    from .engine import run_sweep
    from .spec import build_spec, load_sweep_file

    kw = None
    p = Path(config)
    if p.is_file() and _is_sweep_file(p):
        kw = load_sweep_file(p)
    if kw is None:
        if not vary:
            raise SweepError(f"{config}: nothing to vary (give vary={{key: values}})")
        kw = {"base": str(config), "axes": [], "mode": mode, "fixed": [], "seeds": seeds, "samples": samples,
              "seed": seed, "outputs": outputs, "marks": marks, "name": name, "source": str(config)}
    if vary:
        if not isinstance(vary, dict):
            raise SweepError(f"vary must map keys to values, got {type(vary).__name__}")
        axes = [_axis(k, v) for k, v in vary.items()]
        have = {a.key for a in axes}
        kw["axes"] = [a for a in kw["axes"] if a.key not in have] + axes
    fixed = [set] if isinstance(set, str) else list(set)
    kw["fixed"] = list(kw["fixed"]) + fixed
    if mode != "grid" or kw.get("mode") is None:
        kw["mode"] = mode
    for k, v in (("seeds", seeds), ("samples", samples), ("outputs", outputs), ("marks", marks), ("name", name)):
        if v is not None:
            kw[k] = v
    spec = build_spec(confirm=confirm, **kw)
    return run_sweep(spec, out=out, client=client, workers=workers, scheduler=scheduler, cell_timeout=cell_timeout,
                     retry_failed=retry_failed, progress=progress, log=log, security=security, dashboard=dashboard,
                     resume_hint="call tcement.sweep again with the same arguments")


def _is_sweep_file(p: Path) -> bool:
    """A SWEEP.yaml has a top-level ``base:`` key (a config has ``scene:``)."""
    import yaml

    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except Exception:
        return False
    return isinstance(data, dict) and "base" in data and "scene" not in data


class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        return sweep(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
