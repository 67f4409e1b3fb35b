"""Running one benchmark case: in this process (:func:`run_spec`, the body of the ``_case``
subprocess) or in a fresh interpreter (:func:`run_subprocess`), and turning its result into a
row of ``bench.json`` (:func:`record`)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

from .protocol import MARK  # noqa: F401  (the cli prints it)


def run_spec(spec: dict):
    """Run one case spec in this process (the body of the ``_case`` subprocess)."""
    from . import cases as bc

    kind = spec["kind"]
    if kind == "lattice":
        return bc.lattice_case(spec["shape"], spec["precision"], spec["threads"], spec["collisions"],
                               spec["seconds"], case=spec.get("case"))
    if kind == "scene":
        row = bc.scene_case(spec["source"], threads=spec.get("threads"), seconds=spec["seconds"],
                            precision=spec.get("precision"), overrides=spec.get("overrides", ()),
                            arch=spec.get("arch", "cpu"))
        if spec.get("case"):
            row["case"] = spec["case"]
        return row
    if kind == "cells":
        from .runs import warm_cells

        return warm_cells(spec["values"], spec.get("config"))
    if kind == "hard":
        from ..accuracy import hard_cases

        return {"rows": hard_cases(precisions=spec["precisions"], steps=spec["steps"])}
    if kind == "wp":
        return bc.work_precision(spec["scene"], n_dt=spec["n_dt"], precisions=spec["precisions"],
                                 threads=spec["threads"], duration=spec.get("duration"))
    raise ValueError(f"unknown case kind {kind!r}")


def run_subprocess(spec: dict, timeout: float = 900.0):
    """Run ``spec`` in a fresh interpreter; returns its result, or a dict with ``failed``."""
    cmd = [sys.executable, "-m", "tcement.bench", "_case", json.dumps(spec)]
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    t0 = time.perf_counter()
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {"failed": f"timed out after {timeout:.0f} s", "spec": spec}
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith(MARK)]
    if out.returncode != 0 or not lines:
        tail = (out.stderr or out.stdout).strip().splitlines()[-6:]
        return {"failed": f"exit {out.returncode}: " + " | ".join(tail), "spec": spec}
    res = json.loads(lines[-1][len(MARK):])
    if isinstance(res, dict):
        res["process_s"] = time.perf_counter() - t0
    return res


def record(section: str, spec: dict, rows: list, res: dict | None = None) -> dict | None:
    """Run ``spec`` in a subprocess (or take its result ``res``) and append its row to ``rows``
    tagged with ``section``; a failure becomes a failed row. Returns the row, or None on failure."""
    res = run_subprocess(spec) if res is None else res
    if "failed" in res:
        rows.append(failed_row(section, spec, res))
        return None
    res["section"] = section
    rows.append(res)
    return res


def failed_row(section: str, spec: dict, res: dict) -> dict:
    case = spec.get("case") or spec.get("source") or spec.get("scene") or spec.get("kind")
    print(f"  FAILED {case}: {res['failed']}", flush=True)
    return {"section": section, "case": str(case), "failed": res["failed"], "spec": spec, "masses": None,
            "links": None, "precision": spec.get("precision"), "threads": spec.get("threads"), "dt": None,
            "steps_per_s": None, "link_steps_per_s": None}


def mega(v) -> str:
    return f"{v / 1e6:7.1f} M" if v is not None else "   n/a"

