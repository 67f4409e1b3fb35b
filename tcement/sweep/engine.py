"""Running a sweep on Dask distributed: the cluster, submitting cells, collecting them, resuming.

By default a ``LocalCluster`` on loopback with one single-threaded worker process per core (Taichi
runs on one thread in each cell: ``simulation.threads=1``). ``scheduler="tls://HOST:8786"`` (or
the ``DASK_SCHEDULER_ADDRESS`` environment variable) uses a running cluster instead (cluster.py). The client is
the only writer of the sweep folder: a cell's files come back from its worker and are written
under a temporary name, then renamed to ``cells/<id>/``, with its row in ``cells/<id>.json``.

Resuming: a cell whose ``cells/<id>.json`` exists is not run again (``<id>`` is the start of
the hash of its resolved config and output choices), unless its status is not ``ok`` and
``retry_failed`` is set. A worker lost while running a cell is replaced and the cell is run
again elsewhere (Dask's ``distributed.scheduler.allowed-failures``, 3 by default); after that
the cell is recorded as ``lost``.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path

import yaml

from .cluster import DEFAULT_DASHBOARD, dashboard_address, dashboard_text, n_workers, open_client
from .spec import SweepError, SweepSpec

__all__ = ["run_sweep", "SweepInterrupted", "default_out"]


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; the message says how many cells are done and how to resume."""


def default_out(spec: SweepSpec) -> Path:
    return Path("renders") / "sweeps" / spec.name


# --------------------------------------------------------------------------- the sweep folder
def _check_out(out: Path, spec: SweepSpec) -> None:
    """Refuse a folder that holds something other than this sweep (never overwrite it)."""
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {out}: exists and is not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return
    prev = out / "sweep.resolved.yaml"
    if not prev.is_file():
        raise SweepError(f"--out {out}: the folder exists, is not empty and holds no sweep; use another --out DIR")
    try:
        old = yaml.safe_load(prev.read_text(encoding="utf-8")) or {}
        old_hashes = sorted(c["hash"] for c in old.get("cells", []))
    except Exception:
        raise SweepError(f"{prev}: unreadable; use another --out DIR") from None
    if old_hashes != sorted(c.hash for c in spec.cells):
        was, now = old.get("outputs") or {}, dict(spec.outputs)
        diff = [f"{k}: {was.get(k)} there, {now.get(k)} here" for k in sorted(set(was) | set(now))
                if was.get(k) != now.get(k)]
        why = f"other outputs ({'; '.join(diff)})" if diff else "other configs"
        raise SweepError(f"--out {out}: holds another sweep ({old.get('name')!r}, {len(old_hashes)} cells, {why}); "
                         "use another --out DIR to keep both")


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _load_records(out: Path, spec: SweepSpec) -> dict:
    recs = {}
    for c in spec.cells:
        p = out / "cells" / f"{c.id}.json"
        if p.is_file():
            try:
                r = json.loads(p.read_text())
            except Exception:
                continue
            if r.get("hash") == c.hash and (r.get("status") != "ok" or (out / "cells" / c.id).is_dir()):
                recs[c.id] = r
    return recs


def _store(out: Path, cell, result: dict) -> dict:
    """Write one finished cell: its files to cells/<id>/ (renamed into place), its row to cells/<id>.json."""
    cells = out / "cells"
    final = cells / cell.id
    tmp = cells / f".{cell.id}.{os.getpid()}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    for rel, data in result.get("files", {}).items():
        p = (tmp / rel).resolve()
        if tmp.resolve() not in p.parents:  # a path from a worker never leaves the cell folder
            continue
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    if final.exists():  # an earlier failed attempt of this same cell (--retry-failed)
        shutil.rmtree(final)
    os.replace(tmp, final)
    row = dict(result["row"])
    row["hash"] = cell.hash
    row["id"] = cell.id
    _write_text(cells / f"{cell.id}.json", json.dumps(row, indent=1, default=str) + "\n")
    return row


def _lost_row(cell, err: BaseException) -> dict:
    msg = " ".join(f"{type(err).__name__}: {err}".split())[:500]
    return {"status": "lost", "error": msg, "worker": None, "hash": cell.hash, "id": cell.id}


# --------------------------------------------------------------------------- running
def run_sweep(spec: SweepSpec, out=None, client=None, workers: int | None = None, scheduler: str | None = None,
              cell_timeout: float | None = None, retry_failed: bool = False, progress: bool | None = None,
              log=None, resume_hint: str | None = None, security=None, dashboard=DEFAULT_DASHBOARD, tls=None,
              cli: bool = False):
    """Run the cells of ``spec`` not already done in ``out`` and write the sweep's outputs.
    Returns the results DataFrame (the rows of results.csv). Raises SweepError before anything is
    written; SweepInterrupted on Ctrl-C (finished cells stay). ``security``, ``dashboard`` and
    ``tls`` (the CLI's certificate options) are those of :func:`cluster.open_client`."""
    from . import plots, results
    from .cells import run_cell

    if log is None:
        def log(msg):
            print(msg, file=sys.stderr, flush=True)
    if cell_timeout is not None and not (cell_timeout > 0):
        raise SweepError(f"--cell-timeout must be a number of seconds > 0, got {cell_timeout!r}")
    t0 = time.perf_counter()
    out = Path(out) if out is not None else default_out(spec)
    _check_out(out, spec)
    owned = client is None
    cluster = None
    if not owned and (scheduler or workers is not None or security is not None or tls is not None
                      or dashboard != DEFAULT_DASHBOARD):
        raise SweepError("client= is a running cluster's client: scheduler=, workers=, security= and dashboard= "
                         "choose the cluster when no client is given, so they cannot go with it")
    if owned:
        client, cluster = open_client(workers, scheduler, security=security, dashboard=dashboard, tls=tls, log=log,
                                      cli=cli)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "cells").mkdir(exist_ok=True)
        if not (out / "sweep.resolved.yaml").is_file():
            _write_text(out / "sweep.resolved.yaml",
                        "# tcement sweep: the cells of this folder (rerunning the same sweep resumes it)\n"
                        + yaml.safe_dump(spec.resolved(), sort_keys=False, default_flow_style=None, width=100))
        recs = _load_records(out, spec)
        todo = [c for c in spec.cells
                if c.id not in recs or (retry_failed and recs[c.id].get("status") != "ok")]
        log(f"sweep {spec.name}: {len(spec.cells)} cells, {len(spec.cells) - len(todo)} done before, "
            f"{len(todo)} to run on {n_workers(client)} workers (scheduler {_scheduler_address(client)}); "
            f"dashboard: {dashboard_text(client, off=cluster is not None and dashboard_address(dashboard) is None)}; "
            f"outputs in {out}")
        _run_cells(client, spec, todo, out, recs, cell_timeout, progress, run_cell, log)
    except KeyboardInterrupt:
        done = sum(1 for c in spec.cells if c.id in recs)
        _finish(out, spec, recs, results, plots, log, t0)
        hint = resume_hint or "run the same sweep again"
        raise SweepInterrupted(f"sweep interrupted: {done} of {len(spec.cells)} cells are done in {out}; {hint} "
                               "to resume (done cells are skipped)") from None
    finally:
        if owned:
            try:
                client.close()
            finally:
                if cluster is not None:
                    cluster.close()
    return _finish(out, spec, recs, results, plots, log, t0)


def _scheduler_address(client) -> str:
    try:
        return str(client.scheduler.address)
    except Exception:
        return "unknown"


def _run_cells(client, spec, todo, out, recs, cell_timeout, progress, run_cell, log) -> None:
    from distributed import as_completed

    if not todo:
        return
    tty = sys.stderr.isatty()
    use_bar = tty if progress is None else bool(progress)
    lines = progress is None and not tty  # a log file (nohup): one line per cell instead of a bar
    bar = None
    if use_bar:
        from tqdm import tqdm

        bar = tqdm(total=len(spec.cells), initial=len(spec.cells) - len(todo), unit="cell", desc=spec.name,
                   dynamic_ncols=True)
    stamp = f"{time.time_ns():x}"
    futures = {}
    for c in todo:
        payload = {"id": c.id, "config": c.config_text, "source": c.source, "outputs": dict(spec.outputs)}
        f = client.submit(run_cell, payload, cell_timeout, key=f"tcement-cell-{c.id}-{stamp}", pure=False)
        futures[f] = c
    try:
        for f in as_completed(list(futures)):
            c = futures[f]
            try:
                res = f.result()
                recs[c.id] = _store(out, c, res)
            except Exception as e:  # KilledWorker (lost worker, retries used up), a lost connection
                row = _lost_row(c, e)
                (out / "cells").mkdir(exist_ok=True)
                _write_text(out / "cells" / f"{c.id}.json", json.dumps(row, indent=1) + "\n")
                recs[c.id] = row
            r = recs[c.id]
            if lines:
                done = sum(1 for x in spec.cells if x.id in recs)
                vals = ", ".join(f"{k}={v}" for k, v in c.values.items())
                log(f"cell {done}/{len(spec.cells)} {c.id} ({vals}): {r.get('status')} {r.get('outcome') or ''} "
                    f"{r.get('wall_time_s') or 0:.1f} s")
            if bar is not None:
                bar.set_postfix_str(f"{r.get('status')} {r.get('outcome') or ''}".strip(), refresh=False)
                bar.update(1)
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    finally:
        if bar is not None:
            bar.close()


def _finish(out: Path, spec, recs, results, plots, log, t0):
    df = results.table(spec, recs)
    results.write(df, out)
    from .collapse import collapse_map

    for name, fn in (("phase.png", plots.phase), ("contact_sheet.png", plots.contact_sheet),
                     ("collapse.png", collapse_map)):
        try:
            fn(df, spec, out)
        except Exception as e:  # a plot never loses the table
            log(f"{name} skipped: {type(e).__name__}: {e}")
    counts = df["status"].value_counts().to_dict() if len(df) else {}
    log(f"sweep {spec.name}: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
        + f" in {time.perf_counter() - t0:.1f} s; results in {out}")
    return df
