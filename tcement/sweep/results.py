"""The results table of a sweep: one row per cell, in the sweep's order, written as
``results.csv`` and ``results.parquet`` (pyarrow).

Columns: ``cell`` (the id naming ``cells/<id>/``), one column per varied key named as written
(``cement.stiffness``), ``status`` (ok, failed, timeout, lost), ``outcome`` (resists: 1 fragment,
breaks_in_two: 2, breaks_in_three: 3, shatters: more than 3), ``fragments_final``,
``fragments_max``, ``fragments_after_impact``, ``broken_links``, ``t_first_break``, ``t_impact``
and ``t_collapse`` (s after the release; ``t_collapse``: the first frame with more than one
fragment, empty when the object stayed whole), ``max_damage_final`` (the most worn link's fatigue
damage at the end, 0 to 1), ``steps``, ``wall_time_s`` (the cell on its worker),
``worker`` (its address), ``error`` (one line) and ``config_hash``. Cells not run yet (a sweep
stopped by Ctrl-C) have no row.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["table", "write", "read", "RESULT_COLUMNS"]

RESULT_COLUMNS = ["status", "outcome", "fragments_final", "fragments_max", "fragments_after_impact", "broken_links",
                  "t_first_break", "t_impact", "t_collapse", "max_damage_final", "steps", "wall_time_s", "worker",
                  "error", "config_hash"]
_INTS = ("fragments_final", "fragments_max", "fragments_after_impact", "broken_links", "steps")
_FLOATS = ("t_first_break", "t_impact", "t_collapse", "max_damage_final", "wall_time_s")
_STRS = ("status", "outcome", "worker", "error", "config_hash")


def _cell_value(v):
    """A varied value as a table entry: numbers, booleans and strings as they are, lists as text."""
    if isinstance(v, (list, tuple, dict)):
        import yaml

        return yaml.safe_dump(v, default_flow_style=True, width=10**6).strip()
    return v


def table(spec, records: dict) -> pd.DataFrame:
    """The DataFrame of the cells that have a record, in the sweep's order."""
    rows = []
    for c in spec.cells:
        r = records.get(c.id)
        if r is None:
            continue
        row = {"cell": c.id}
        for k in spec.keys:
            row[k] = _cell_value(c.values.get(k))
        for k in RESULT_COLUMNS:
            row[k] = r.get(k) if k != "config_hash" else c.hash
        rows.append(row)
    df = pd.DataFrame(rows, columns=["cell", *spec.keys, *RESULT_COLUMNS])
    return _types(df)


def _types(df: pd.DataFrame) -> pd.DataFrame:
    for k in _INTS:
        df[k] = pd.array([None if v is None or (isinstance(v, float) and v != v) else int(v) for v in df[k]],
                         dtype="Int64")
    for k in _FLOATS:
        df[k] = pd.to_numeric(df[k], errors="coerce").astype("float64")
    for k in _STRS:
        df[k] = df[k].astype("object").where(df[k].notna(), np.nan)  # NaN, as pandas.read_csv gives
    return df


def write(df: pd.DataFrame, out: Path) -> None:
    """results.csv and results.parquet, each under a temporary name then renamed."""
    out = Path(out)
    for name, fn in (("results.csv", lambda p: df.to_csv(p, index=False)),
                     ("results.parquet", lambda p: df.to_parquet(p, index=False, engine="pyarrow"))):
        tmp = out / f".{name}.{os.getpid()}.tmp"
        try:
            fn(tmp)
            os.replace(tmp, out / name)
        finally:
            if tmp.exists():
                tmp.unlink()


def read(out) -> pd.DataFrame:
    """results.csv of a sweep folder, typed like :func:`table`."""
    return pd.read_csv(Path(out) / "results.csv")
