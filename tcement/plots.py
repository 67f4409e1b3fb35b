"""PNG plots of a run's metrics table (matplotlib, Agg backend, no pyplot global state).

``plot_metrics(rows_or_csv, out_dir)`` writes ``out_dir/plots/energy.png`` (kinetic, potential
and total energy, J, against simulated time, s) and ``out_dir/plots/fracture.png`` (broken
cement links and fragments against time). The table has columns ``t``, ``kinetic``,
``potential``, ``broken_links``, ``fragments`` (``total`` optional: kinetic + potential);
it is a list of dicts or the path of a CSV file with a header row.

Each figure is drawn once, when it is saved: fixed margins instead of ``tight_layout`` (which
draws the whole figure once more to measure its labels) and legends in a row above the axes
instead of ``loc="best"`` (which tries every corner against the data).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

REQUIRED = ("t", "kinetic", "potential", "broken_links", "fragments")
#: Figure size (inches) and the fixed margins (fractions of the figure) of both plots.
FIGSIZE = (8, 4.5)
MARGINS = dict(left=0.1, right=0.9, bottom=0.12, top=0.9)
#: A legend in one row just above the axes, left; the title goes to the right of it.
LEGEND = dict(loc="lower left", bbox_to_anchor=(0.0, 1.0), borderaxespad=0.2, frameon=False)


def _load(rows_or_csv) -> list[dict]:
    if isinstance(rows_or_csv, (str, os.PathLike)):
        path = Path(rows_or_csv)
        if not path.exists():
            raise FileNotFoundError(f"metrics table {path} does not exist")
        with open(path, newline="") as fh:
            return list(csv.DictReader(fh))
    return list(rows_or_csv)


def _column(rows, key) -> np.ndarray | None:
    vals = []
    for r in rows:
        v = r.get(key) if isinstance(r, dict) else getattr(r, key, None)
        if v is None or v == "":
            vals.append(np.nan)
            continue
        try:
            vals.append(float(v))
        except (TypeError, ValueError):
            raise ValueError(f"metrics column {key!r} has a non-numeric value {v!r}") from None
    a = np.asarray(vals, dtype=np.float64)
    return None if np.all(np.isnan(a)) else a


def metrics_columns(rows_or_csv) -> dict:
    """The metrics table as numpy columns (float64); raises ValueError naming missing columns."""
    rows = _load(rows_or_csv)
    if not rows:
        raise ValueError("the metrics table is empty")
    cols = {k: _column(rows, k) for k in set(REQUIRED) | {"total"}}
    missing = [k for k in REQUIRED if cols[k] is None]
    if missing:
        raise ValueError(f"the metrics table lacks column(s) {missing}; it needs {list(REQUIRED)}")
    if cols["total"] is None:
        cols["total"] = cols["kinetic"] + cols["potential"]
    return cols


def _save(fig, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        fig.savefig(tmp, format="png", dpi=110)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def plot_metrics(rows_or_csv_path, out_dir, title: str | None = None, parallel: bool = False) -> dict:
    """Write ``plots/energy.png`` and ``plots/fracture.png`` under ``out_dir``; returns
    {"energy": path, "fracture": path}. ``parallel``: draw the second figure in a forked copy of
    this process meanwhile (the plot helper does: its run waits for the plots with a core idle;
    drawn here after all if the copy fails or takes over :data:`COPY_WAIT_S`). Only a process
    running no other thread forks (:func:`_fork`); elsewhere both are drawn here."""
    c = metrics_columns(rows_or_csv_path)
    out = Path(out_dir) / "plots"
    suffix = f" - {title}" if title else ""
    child = _fork() if parallel else None
    if child == 0:  # the copy: the fracture plot, then leave at once (exit code 1: failed)
        code = 1
        try:
            _fracture_figure(c, out, suffix)
            code = 0
        finally:
            os._exit(code)
    energy = _energy_figure(c, out, suffix)
    if child is not None and _waited(child):
        fracture = out / "fracture.png"
    else:
        fracture = _fracture_figure(c, out, suffix)
    return {"energy": energy, "fracture": fracture}


#: Seconds the parent waits for its forked copy's figure before killing it and drawing it itself.
COPY_WAIT_S = 60.0


def _fork():
    """A forked copy of this process (0 in the copy, its pid here), or None where there is no
    fork, it fails, or another Python thread runs here (a copy of a threaded process may hang on
    a lock another thread held; the plot helper runs none)."""
    import threading

    fork = getattr(os, "fork", None)
    if fork is None or threading.active_count() > 1:
        return None
    try:
        return fork()
    except OSError:
        return None


def _waited(pid: int, timeout: float | None = None) -> bool:
    """Wait for the copy ``pid`` (at most ``timeout`` s, default :data:`COPY_WAIT_S`; a copy
    still running then is killed); True when it wrote its figure."""
    import time

    deadline = time.monotonic() + (COPY_WAIT_S if timeout is None else timeout)
    try:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                return os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
            if time.monotonic() > deadline:
                os.kill(pid, 9)
                os.waitpid(pid, 0)
                return False
            time.sleep(0.002)
    except OSError:
        return False


def _energy_figure(c, out: Path, suffix: str) -> Path:
    from matplotlib.figure import Figure

    t = c["t"]
    fig = Figure(figsize=FIGSIZE)
    fig.subplots_adjust(**MARGINS)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(t, c["kinetic"], label="kinetic", color="#d95f02", lw=1.4)
    ax.plot(t, c["potential"], label="potential", color="#1b9e77", lw=1.4)
    ax.plot(t, c["total"], label="total", color="#333333", lw=1.8, ls="--")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("energy (J)")
    ax.set_title("Energies" + suffix, loc="right")
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=3, **LEGEND)
    return _save(fig, out / "energy.png")


def _fracture_figure(c, out: Path, suffix: str) -> Path:
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    t = c["t"]
    fig = Figure(figsize=FIGSIZE)
    fig.subplots_adjust(**MARGINS)
    ax = fig.add_subplot(1, 1, 1)
    ax.step(t, c["broken_links"], where="post", color="#c0392b", lw=1.6, label="broken cement links")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("broken cement links", color="#c0392b")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax2 = ax.twinx()
    ax2.step(t, c["fragments"], where="post", color="#2c3e90", lw=1.6, label="fragments")
    ax2.set_ylabel("fragments", color="#2c3e90")
    ax2.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax2.set_ylim(bottom=0, top=max(1.0, float(np.nanmax(c["fragments"]))) * 1.15 + 0.5)
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], ncol=2, **LEGEND)
    ax.set_title("Fracture" + suffix, loc="right")
    return _save(fig, out / "fracture.png")


def serve() -> int:
    """The body of a plot helper process (:class:`tcement.run.plotter.BackgroundPlots`): import
    matplotlib now, while the run that started it is still building and stepping, then wait for
    ``{"rows", "out", "title"}`` as JSON on stdin and write the plots. Exit code 0 when written;
    1 with one line on stderr otherwise."""
    import json
    import sys

    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401  (the imports are the point)
    from matplotlib.figure import Figure  # noqa: F401

    try:
        job = json.load(sys.stdin)
        plot_metrics(job["rows"], job["out"], title=job.get("title"), parallel=True)
    except Exception as e:  # noqa: BLE001 (the run falls back to drawing the plots itself)
        print(f"{type(e).__name__}: {e}", file=sys.stderr)
        return 1
    return 0
