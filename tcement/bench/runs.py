"""``tcement bench runs``: what a user waits for. Each paper scene is run as a user runs it, ``tcement
run CONFIG --no-video`` in a fresh process, and the command's wall clock (and CPU time) is set
against ``summary.json``'s ``sim_wall_s`` (stepping with the per-frame measures) and its
``timings`` split. Then a warm worker: one process runs the medium column's sweep cells one
after another (``tcement.sweep.cells.run_cell``, as a sweep worker does, with its still), and each
cell's wall time is set against its stepping.

Targets (issue 22, this project's 2-core machine): the command's wall clock minus ``sim_wall_s``
at most ``sim_wall_s``; ``steps_per_s * dt`` at least 2.0 for the columns and 1.0 for the walls;
a warm worker's cell at most 1 s over its stepping.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The scenes of issue 22 and the real-time factor each should reach.
SCENES = {"column_breaks_in_three": 2.0, "column_shatters": 2.0, "wall_hexa": 1.0, "wall_lego": 1.0}
#: The warm worker's cells: the medium column with these cement peak ratios.
CELL_VALUES = (1.02, 1.03, 1.04, 1.05)


def _config_path(name: str) -> Path | None:
    for root in (Path.cwd(), Path(__file__).resolve().parents[2]):
        p = root / "configs" / f"{name}.yaml"
        if p.is_file():
            return p
    return None


def run_command(config: Path, extra=()) -> dict:
    """``tcement run CONFIG --no-video`` in a fresh process: its wall clock, CPU time and summary."""
    with tempfile.TemporaryDirectory(prefix="tcement-bench-run-") as tmp:
        env = dict(os.environ)
        env.pop("OPENBLAS_NUM_THREADS", None)  # as a user's shell: the CLI sets what it needs
        cmd = [sys.executable, "-m", "tcement.cli", "run", str(config), "--no-video", "--out", tmp, "--force",
               "--quiet", *extra]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if p.returncode != 0:
            tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
            return {"failed": f"exit {p.returncode}: " + " | ".join(tail)}
        s = json.loads((Path(tmp) / "summary.json").read_text())
    sim = float(s["sim_wall_s"])
    return {"command_wall_s": wall, "command_cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "sim_wall_s": sim, "fixed_s": wall - sim, "realtime_factor": (s["steps_per_s"] or 0.0) * s["dt"],
            "steps_per_s": s["steps_per_s"], "dt": s["dt"], "masses": s["masses"], "links": s["links"],
            "execution": (s.get("execution") or {}).get("mode"), "timings": s.get("timings") or {},
            "fragments_final": s["fragments_final"], "broken_links": s["broken_links"]}


def warm_cells(values=CELL_VALUES, config: str | None = None) -> dict:
    """The body of the warm-worker case (run in its own process): the medium column's cells one
    after another in this process, each with a still. Returns a row per cell."""
    from ..config import dump_config, load_config
    from ..sweep.cells import run_cell

    path = Path(config) if config else _config_path("column_breaks_in_three")
    rows = []
    for k, v in enumerate(values):
        cfg = load_config(path, [f"cement.peak_ratio={v}", "simulation.threads=1"])
        cell = {"id": f"bench{k}", "config": dump_config(cfg), "source": str(path),
                "outputs": {"still": True, "video": False, "frames": False}}
        t0 = time.perf_counter()
        res = run_cell(cell)
        wall = time.perf_counter() - t0
        row = {"cell": k, "value": v, "status": res["row"]["status"], "error": res["row"].get("error"),
               "cell_wall_s": wall}
        if "summary.json" in res["files"]:
            s = json.loads(res["files"]["summary.json"])
            t = s.get("timings") or {}
            row.update(timings=t, stepping_s=t.get("stepping_s"), sim_wall_s=s["sim_wall_s"],
                       overhead_s=wall - (t.get("stepping_s") or 0.0), fragments_final=s["fragments_final"])
        rows.append(row)
    return {"rows": rows}


def runs(repeats: int = 3, scenes=tuple(SCENES), cells=CELL_VALUES) -> tuple:
    """The section: rows (one per command and per warm cell) and a summary (best of the repeats
    of each scene, and the warm cells after the first). Returns (rows, summary)."""
    rows, best = [], {}
    for rep in range(int(repeats)):
        for name in scenes:
            path = _config_path(name)
            if path is None:
                print(f"  {name}: no configs/{name}.yaml here, skipped", flush=True)
                continue
            r = run_command(path)
            r.update(section="runs", case=f"run_{name}", scene=name, repeat=rep)
            rows.append(r)
            if "failed" in r:
                print(f"  FAILED {name}: {r['failed']}", flush=True)
                continue
            t = r["timings"]
            print(f"  {name:24s} command {r['command_wall_s']:6.2f} s (cpu {r['command_cpu_s']:5.2f}), sim_wall "
                  f"{r['sim_wall_s']:5.2f} s, fixed {r['fixed_s']:5.2f} s, real-time x{r['realtime_factor']:.2f} "
                  f"({r['execution']}); startup {t.get('startup_s') or 0:.2f} compile {t.get('compile_s', 0):.2f} "
                  f"plots {t.get('plots_s', 0):.2f}", flush=True)
            if name not in best or r["command_wall_s"] < best[name]["command_wall_s"]:
                best[name] = r
    summary = {"runs": {k: {"command_wall_s": v["command_wall_s"], "sim_wall_s": v["sim_wall_s"],
                            "fixed_s": v["fixed_s"], "realtime_factor": v["realtime_factor"],
                            "target_realtime": SCENES.get(k), "timings": v["timings"]} for k, v in best.items()}}
    if cells:
        from .protocol import MARK as CASE_MARK

        cmd = [sys.executable, "-m", "tcement.bench", "_case", json.dumps({"kind": "cells", "values": list(cells)})]
        p = subprocess.run(cmd, capture_output=True, text=True)
        lines = [ln for ln in p.stdout.splitlines() if ln.startswith(CASE_MARK)]
        if p.returncode != 0 or not lines:
            tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
            print(f"  FAILED warm cells: exit {p.returncode}: {' | '.join(tail)}", flush=True)
        else:
            for r in json.loads(lines[-1][len(CASE_MARK):])["rows"]:
                r.update(section="runs", case="warm_cell")
                rows.append(r)
                print(f"  warm cell {r['cell']} (peak_ratio {r['value']}): {r['cell_wall_s']:.2f} s, stepping "
                      f"{r.get('stepping_s') or 0:.2f} s, over stepping {r.get('overhead_s') or 0:.2f} s", flush=True)
            warm = [r for r in rows if r.get("case") == "warm_cell" and r["cell"] > 0 and "overhead_s" in r]
            if warm:
                summary["runs_cells"] = {"cells": len(warm), "worst_overhead_s": max(r["overhead_s"] for r in warm),
                                         "mean_cell_wall_s": sum(r["cell_wall_s"] for r in warm) / len(warm)}
    return rows, summary
