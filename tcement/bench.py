"""Benchmarks (``python -m tcement.bench`` / ``tcement bench``). Not tests: nothing here asserts.

Sections (each case runs in a fresh subprocess: one Taichi init per thread count, and a clean
peak-memory reading):

``core``       the reference lattice of the performance targets (spacing 1 cm, 10 g masses,
               k = 1000 N/m, undamped, no gravity, T = 1e-4 s, axis + body-diagonal links),
               10x10x16 and 40x40x40, f32 and f64, 1 and 2 threads.
``scaling``    the same lattice from 10^3 to 10^6 masses, contacts off and on (cubes of 5^3
               masses as separate atoms), f32 and f64, 1 and 2 threads; cost per mass-step and
               peak memory per mass; a log-log plot.
``precision``  speed against error: each step size from the stability bound down by factors of 2
               and each precision, against a float64 reference at a step 4x smaller than the
               smallest, for a smooth elastic scene (convergence order printed) and a fracture
               scene (broken links and fragments).
``scenes``     every paper scene of configs/*.yaml (when tcement.config / tcement.scenes import)
               and the built-in 1,563-mass stand-ins, at their configured step: real-time factor.
``all``        (default) all four, then the report.
``pile``       the 1,563-mass pile with contacts on and off (prints only).

Options (every section): ``--quick`` (small sizes, short times: a smoke run of ~1.5 min),
``--seconds S`` (measuring time per throughput case), ``--out DIR`` (default renders/bench),
``--no-write``; ``all --skip scaling,...``; per section ``--sizes``, ``--precisions``,
``--threads``; ``scaling --collisions off,on``; ``precision --scenes``, ``--duration``;
``scenes --configs DIR|GLOB``. A full run is about 10-13 minutes on 2 cores.

Writes ``<out>/bench.json`` (machine + one row per measurement; sections run now replace their
old rows, others are kept), ``<out>/report.md`` (tables, targets next to the measured values)
and plots in ``<out>/`` (default ``renders/bench``). Rates count each link once per step.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from .bench_cases import build_pile  # noqa: F401  (kept for callers of tcement.bench.build_pile)

LATTICES = {"small": (10, 10, 16), "large": (40, 40, 40)}
SCALING = {"1e3": (10, 10, 10), "1e4": (20, 20, 25), "1e5": (40, 50, 50), "1e6": (100, 100, 100)}
MARK = "BENCH_JSON "
SECTIONS = ("core", "scaling", "precision", "scenes", "links", "peers", "vulkan")
DEFAULT_OUT = os.path.join("renders", "bench")

# What one full run does (and what --quick shrinks it to).
FULL = {
    "core": {"sizes": ["small", "large"], "precisions": ["f32", "f64"], "threads": [1, 2], "seconds": 2.0},
    "scaling": {"sizes": list(SCALING), "precisions": ["f32", "f64"], "threads": [1, 2],
                "collisions": [False, True], "seconds": 1.5},
    "precision": {"scenes": ["elastic", "fracture"], "n_dt": {"elastic": 5, "fracture": 4},
                  "precisions": ["f32", "f64"], "threads": 2, "durations": {}},
    "scenes": {"seconds": 3.0, "standins": ["hexwall_standin_1563", "pile_1563_contacts", "pile_1563_nocontacts"],
               "overrides": []},
    "links": {"seconds": 3.0},
    "peers": {"sizes": ["small", "large"], "precisions": ["f32", "f64"], "threads": [1, 2], "seconds": 2.0,
              "repeats": 3},
    "vulkan": {"seconds": 3.0},
}
QUICK = {
    "core": {"sizes": ["small"], "precisions": ["f32", "f64"], "threads": [2], "seconds": 0.3},
    "scaling": {"sizes": ["1e3", "1e4"], "precisions": ["f32"], "threads": [2], "collisions": [False, True],
                "seconds": 0.3},
    "precision": {"scenes": ["elastic", "fracture"], "n_dt": 3, "precisions": ["f32", "f64"], "threads": 2,
                  "durations": {"elastic": 0.05, "fracture": 0.02}, "fracture_precisions": ["f64"]},
    "scenes": {"seconds": 0.3, "standins": ["hexwall_standin_1563"], "overrides": ["simulation.settle_time=0"]},
    "links": {"seconds": 0.3},
    "peers": {"sizes": ["small"], "precisions": ["f32"], "threads": [1, 2], "seconds": 0.3, "repeats": 1},
    "vulkan": {"seconds": 0.3},
}


# --------------------------------------------------------------------------- in-process cases (old API)
def run_core_case(size: str, precision: str, threads: int, seconds: float = 2.0) -> dict:
    """One reference-lattice measurement in this process (Taichi initialised with ``threads``)."""
    from .bench_cases import lattice_case

    return lattice_case(LATTICES[size], precision, threads, collisions=False, seconds=seconds, case=f"core_{size}")


def run_pile_case(collisions: bool, precision: str, threads: int, seconds: float = 3.0) -> dict:
    from .bench_cases import scene_case

    row = scene_case("pile_1563_contacts" if collisions else "pile_1563_nocontacts", threads=threads,
                     seconds=seconds, precision=precision)
    row["case"] = "pile_1563_" + ("contacts" if collisions else "nocontacts")
    return row


def _run_spec(spec: dict):
    """Run one case spec in this process (the body of the ``_case`` subprocess)."""
    from . import bench_cases as bc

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
    if kind == "wp":
        return bc.work_precision(spec["scene"], n_dt=spec["n_dt"], precisions=spec["precisions"],
                                 threads=spec["threads"], duration=spec.get("duration"))
    raise ValueError(f"unknown case kind {kind!r}")


# --------------------------------------------------------------------------- subprocesses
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


def _case(section: str, spec: dict, rows: list, res: dict | None = None) -> dict | None:
    """Run ``spec`` in a subprocess (or take its result ``res``) and append its row to ``rows``
    tagged with ``section``; a failure becomes a failed row. Returns the row, or None on failure."""
    res = run_subprocess(spec) if res is None else res
    if "failed" in res:
        rows.append(_failed_row(section, spec, res))
        return None
    res["section"] = section
    rows.append(res)
    return res


def _failed_row(section: str, spec: dict, res: dict) -> dict:
    case = spec.get("case") or spec.get("source") or spec.get("scene") or spec.get("kind")
    print(f"  FAILED {case}: {res['failed']}", flush=True)
    return {"section": section, "case": str(case), "failed": res["failed"], "spec": spec, "masses": None,
            "links": None, "precision": spec.get("precision"), "threads": spec.get("threads"), "dt": None,
            "steps_per_s": None, "link_steps_per_s": None}


def _m(v) -> str:
    return f"{v / 1e6:7.1f} M" if v is not None else "   n/a"


# --------------------------------------------------------------------------- sections
def core(seconds: float = 2.0, sizes=("small", "large"), precisions=("f32", "f64"), threads=(1, 2)):
    """Every core case in a fresh subprocess."""
    rows = []
    for size in sizes:
        for prec in precisions:
            for th in threads:
                spec = {"kind": "lattice", "shape": list(LATTICES[size]), "precision": prec, "threads": int(th),
                        "collisions": False, "seconds": float(seconds), "case": f"core_{size}"}
                res = _case("core", spec, rows)
                if res is None:
                    continue
                print(f"{res['case']:11s} {res['masses']:7d} masses {res['links']:7d} links {prec} "
                      f"{th} thr: {res['steps_per_s']:10.0f} steps/s {_m(res['link_steps_per_s'])} link-steps/s "
                      f"{_m(res['mass_steps_per_s'])} mass-steps/s", flush=True)
    return rows


def scaling(seconds: float = 1.5, sizes=tuple(SCALING), precisions=("f32", "f64"), threads=(1, 2),
            collisions=(False, True)):
    rows = []
    for size in sizes:
        shape = SCALING[size]
        for coll in collisions:
            for prec in precisions:
                for th in threads:
                    spec = {"kind": "lattice", "shape": list(shape), "precision": prec, "threads": int(th),
                            "collisions": bool(coll), "seconds": float(seconds),
                            "case": f"scaling_{size}_{'contacts' if coll else 'nocontacts'}"}
                    res = _case("scaling", spec, rows)
                    if res is None:
                        continue
                    print(f"{res['case']:24s} {res['masses']:8d} masses {prec} {th} thr: "
                          f"{res['steps_per_s']:9.1f} steps/s {_m(res['link_steps_per_s'])} link-steps/s "
                          f"{res['ns_per_mass_step']:6.2f} ns/mass-step {res['bytes_per_mass']:7.0f} B/mass "
                          f"rebuilds {res['grid_rebuilds']}", flush=True)
    return rows


def precision(scenes=("elastic", "fracture"), n_dt=5, precisions=("f32", "f64"), threads: int = 2,
              durations=None, fracture_precisions=None):
    """Work-precision suites (one subprocess per scene). ``n_dt``: step sizes per scene (an int,
    or a dict scene -> int). Returns (rows, summary)."""
    rows, summary = [], {}
    for scene in scenes:
        precs = list(fracture_precisions) if (scene == "fracture" and fracture_precisions) else list(precisions)
        nd = n_dt.get(scene, 4) if isinstance(n_dt, dict) else n_dt
        spec = {"kind": "wp", "scene": scene, "n_dt": int(nd), "precisions": precs, "threads": threads,
                "duration": (durations or {}).get(scene)}
        res = run_subprocess(spec)
        if "failed" in res:
            rows.append(_failed_row("precision", spec, res))
            continue
        for r in res["rows"]:
            r["section"] = "precision"
        rows.extend(res["rows"])
        summary[scene] = {"order": res["order"], "dts": res["dts"], "ref_dt": res["ref_dt"],
                          "elastic_samples": res["elastic_samples"], "samples": res["samples"]}
        print_wp(res["rows"], res["order"], scene)
    return rows, summary


def print_wp(rows, order, scene) -> None:
    ref = next(r for r in rows if r["role"] == "reference")
    print(f"work-precision '{scene}': {ref['masses']} masses, {ref['sim_time']:.4g} s simulated, stability bound "
          f"{ref['stability_dt']:.4g} s, reference f64 dt={ref['dt']:.4g} s (broken {ref['broken_links']}, "
          f"fragments {ref['fragments']})", flush=True)
    for r in rows:
        if r["role"] != "measure":
            continue
        e = r["error"]
        print(f"  {r['precision']} dt={r['dt']:.4g} s ({r['dt_over_bound']:.4g} bound): "
              f"{r['wall_per_sim_s']:8.3f} wall s per simulated s, pos err {e['position']:.3e} atom, "
              f"energy err {e['energy']:.3e}, broken {e['broken_links']} (ref {e['broken_links_ref']}), "
              f"fragments {e['fragments']} (ref {e['fragments_ref']})", flush=True)
    for prec, o in order.items():
        txt = ", ".join("n/a" if v is None else f"{v:.2f}" for v in o)
        print(f"  observed convergence order ({scene}, {prec}, position, log2 of successive error ratios): {txt}",
              flush=True)


def find_configs(pattern: str | None = None) -> list:
    """configs/*.yaml next to the working directory or the package."""
    if pattern:
        p = Path(pattern)
        return sorted(glob.glob(str(p / "*.yaml"))) if p.is_dir() else sorted(glob.glob(pattern))
    for root in (Path.cwd(), Path(__file__).resolve().parent.parent):
        found = sorted(glob.glob(str(root / "configs" / "*.yaml")))
        if found:
            return found
    return []


def scenes(seconds: float = 3.0, configs=None, standins=("hexwall_standin_1563",), threads=None, overrides=()):
    """Every config scene (when the config/scenes modules import) and the stand-ins."""
    rows, notes = [], []
    paths = find_configs(configs) if configs != "" else []
    if paths:
        try:
            from .config import load_config  # noqa: F401
            from .scenes import build_scene  # noqa: F401
        except Exception as e:  # another engineer's module, possibly unfinished
            notes.append(f"config scenes skipped: tcement.config / tcement.scenes do not import ({e!r})")
            paths = []
    else:
        notes.append("no configs/*.yaml found: only the built-in stand-ins were measured")
    for src in list(paths) + list(standins):
        spec = {"kind": "scene", "source": src, "threads": threads, "seconds": float(seconds),
                "overrides": list(overrides) if src in paths else []}
        res = run_subprocess(spec)
        if "failed" in res and spec["overrides"]:
            spec["overrides"] = []
            res = run_subprocess(spec)
        res = _case("scenes", spec, rows, res)
        if res is None:
            continue
        print(f"{res['case']:32s} {res['masses']:6d} masses {res['links']:6d} links {res['precision']} "
              f"{res['threads']} thr dt={res['dt']:.3g} s: {res['steps_per_s']:8.0f} steps/s "
              f"real-time x{res['realtime_factor']:.2f} rebuilds {res['grid_rebuilds']}", flush=True)
    for n in notes:
        print("  note:", n, flush=True)
    return rows, notes


def pile(seconds: float = 3.0, precisions=("f32",), threads=(2,)):
    rows = []
    for coll in (True, False):
        for prec in precisions:
            for th in threads:
                spec = {"kind": "scene", "source": "pile_1563_contacts" if coll else "pile_1563_nocontacts",
                        "threads": int(th), "seconds": float(seconds), "precision": prec}
                row = run_subprocess(spec)
                if "failed" in row:
                    print(f"  FAILED: {row['failed']}", flush=True)
                    continue
                row["case"] = "pile_1563_" + ("contacts" if coll else "nocontacts")
                rows.append(row)
                print(f"{row['case']:22s} {row['masses']} masses {prec} {th} thr: {row['steps_per_s']:8.0f} steps/s "
                      f"dt={row['dt']:.3g} s real-time x{row['realtime_factor']:.2f} "
                      f"grid rebuilds {row['grid_rebuilds']}", flush=True)
    return rows


# --------------------------------------------------------------------------- machine, files
def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(pkg: str) -> str | None:
    try:
        from importlib.metadata import version

        return version(pkg)
    except Exception:
        return None


def _git() -> dict:
    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip() != ""
        return {"commit": head or None, "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def machine() -> dict:
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = os.cpu_count()
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    try:
        mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        mem = None
    from . import __version__

    return {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "cpu": _cpu_model(), "cores": os.cpu_count(),
            "cores_available": affinity, "memory_bytes": mem, "machine": platform.machine(),
            "system": platform.platform(), "python": platform.python_version(), "taichi": _version("taichi"),
            "numpy": _version("numpy"), "tcement": __version__, "git": _git(), "loadavg_start": load,
            "processor": platform.processor(), "cpus": os.cpu_count()}


def merge_and_write(out: str, new_rows: list, sections_run: list, summary: dict, notes: list, quick: bool,
                    mach: dict) -> dict:
    """Merge into ``out/bench.json`` (rows of the sections run now replace the old ones), then
    write report.md and the plots. Returns the data written."""
    from .bench_report import write_plots, write_report

    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "bench.json")
    old = {}
    if os.path.exists(path):
        try:
            with open(path) as fh:
                old = json.load(fh)
        except (OSError, ValueError):
            old = {}
    rows = [r for r in old.get("rows", []) if r.get("section") not in sections_run] + list(new_rows)
    sec = dict(old.get("sections", {}))
    try:
        mach["loadavg_end"] = list(os.getloadavg())
    except OSError:
        pass
    for s in sections_run:
        sec[s] = {"date": mach["date"], "quick": bool(quick), "git": mach.get("git"), "notes": notes.get(s, [])}
    summ = dict(old.get("summary", {}))
    summ.update(summary)
    data = {"machine": mach, "sections": sec, "summary": summ, "rows": rows}
    with open(path, "w") as fh:
        json.dump(data, fh, indent=1, default=float)
    plots = write_plots(data, out)
    write_report(data, out, plots)
    print(f"wrote {path}, {os.path.join(out, 'report.md')}" + "".join(f", {p}" for p in plots), flush=True)
    return data


#: The large wall of the damped-links case: the hexa wall at 10 rows of 30 atoms (15,603 masses).
BIG_WALL = ["scene.walls.0.rows=10", "scene.walls.0.per_row=30"]


def links(seconds: float = 3.0):
    """Cost per link-step of damped atom and cement links (the 15,603-mass hexa wall, before the
    impact: contacts and ground included) against the bare undamped lattice, each run serial (1
    thread) and with the solver's own choice. Returns (rows, summary)."""
    rows = []
    cfg = os.path.join("configs", "wall_hexa.yaml")
    specs = [{"kind": "lattice", "shape": list(LATTICES["large"]), "precision": "f32", "threads": 1,
              "collisions": False, "seconds": float(seconds), "case": "links_lattice_large"},
             {"kind": "lattice", "shape": list(LATTICES["large"]), "precision": "f32", "threads": 2,
              "collisions": False, "seconds": float(seconds), "case": "links_lattice_large"}]
    if os.path.exists(cfg):
        for th in (1, None):
            specs.append({"kind": "scene", "source": cfg, "threads": th, "seconds": float(seconds),
                          "overrides": BIG_WALL + ["simulation.settle_time=0"], "case": "links_wall_15603"})
    for spec in specs:
        r = _case("links", spec, rows)
        if r is not None:
            print(f"  {r['case']:20s} {r['masses']:6d} masses {r['links']:7d} links {r.get('execution')}: "
                  f"{1e9 / r['link_steps_per_s']:.2f} ns/link-step ({r['steps_per_s']:.0f} steps/s)", flush=True)
    ok = [r for r in rows if not r.get("failed")]
    summ = {}
    lat = [r for r in ok if r["case"] == "links_lattice_large"]
    wall = [r for r in ok if r["case"] == "links_wall_15603"]
    if lat and wall:
        best_lat = max(lat, key=lambda r: r["link_steps_per_s"])
        best_wall = max(wall, key=lambda r: r["link_steps_per_s"])
        summ = {"lattice_ns_per_link_step": 1e9 / best_lat["link_steps_per_s"],
                "wall_ns_per_link_step": 1e9 / best_wall["link_steps_per_s"],
                "ratio": best_lat["link_steps_per_s"] / best_wall["link_steps_per_s"]}
        print(f"  damped wall / bare lattice cost per link-step: x{summ['ratio']:.2f}", flush=True)
    return rows, {"links": summ}


def vulkan(seconds: float = 3.0):
    """The medium column stepped on ``arch=vulkan``: here Mesa's lavapipe, Vulkan on the CPU, so a
    check that the GPU code path runs, not a speed figure. Returns (rows, notes)."""
    from .render.vulkan import rendering_available

    ok, why = rendering_available()
    if not ok:
        print(f"  vulkan skipped: {why}", flush=True)
        return [], [f"skipped: {why}"]
    rows = []
    cfg = os.path.join("configs", "column_breaks_in_three.yaml")
    r = _case("vulkan", {"kind": "scene", "source": cfg, "seconds": float(seconds), "arch": "vulkan",
                         "case": "vulkan_column_breaks_in_three"}, rows)
    if r is not None:
        r["device"] = "lavapipe (CPU Vulkan): correctness path, not a speed figure"
        print(f"  {r['case']}: {r['steps_per_s']:.0f} steps/s on lavapipe (not a speed figure)", flush=True)
    return rows, ["arch vulkan on lavapipe: a check of the GPU code path, not a speed figure"]


# --------------------------------------------------------------------------- CLI
def _csv(s, typ=str):
    return [typ(v) for v in str(s).split(",") if v != ""]


def _common(p, seconds_default=None):
    p.add_argument("--quick", action="store_true", help="small sizes and short times (a smoke run)")
    p.add_argument("--seconds", type=float, default=seconds_default,
                   help="measuring time per throughput case, s (default: per section)")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--no-write", action="store_true", help="print only; write no files")


def build_parser():
    p = argparse.ArgumentParser(prog="tcement bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what")
    a = sub.add_parser("all", help="core + scaling + precision + scenes, then the report (default)")
    _common(a)
    a.add_argument("--skip", default="", help="comma list of sections to leave out")
    c = sub.add_parser("core", help="reference lattices: steps/s and link-steps/s")
    _common(c)
    c.add_argument("--sizes", default=None, help="small,large")
    c.add_argument("--precisions", default=None)
    c.add_argument("--threads", default=None, help="comma list, e.g. 1,2")
    c.add_argument("--json", help="also write the rows to this JSON file")
    s = sub.add_parser("scaling", help="lattices of 1e3..1e6 masses, contacts on/off: cost per mass-step")
    _common(s)
    s.add_argument("--sizes", default=None, help=",".join(SCALING))
    s.add_argument("--precisions", default=None)
    s.add_argument("--threads", default=None)
    s.add_argument("--collisions", default=None, help="off,on")
    w = sub.add_parser("precision", help="work-precision: wall time against error for each step size")
    _common(w)
    w.add_argument("--scenes", default=None, help="elastic,fracture")
    w.add_argument("--sizes", type=int, default=None, help="number of step sizes (bound / 2^k)")
    w.add_argument("--precisions", default=None)
    w.add_argument("--threads", type=int, default=None)
    w.add_argument("--duration", type=float, default=None, help="simulated time per run, s (default per scene)")
    sc = sub.add_parser("scenes", help="configs/*.yaml and stand-ins: real-time factor at the configured step")
    _common(sc)
    sc.add_argument("--configs", default=None, help="a folder or glob of YAML configs (default configs/*.yaml)")
    sc.add_argument("--threads", type=int, default=None, help="default: each config's own")
    lk = sub.add_parser("links", help="damped links: the 15,603-mass wall against the bare lattice per link-step")
    _common(lk)
    pe = sub.add_parser("peers", help="LAMMPS side by side on the reference lattices (extra 'peers')")
    _common(pe)
    pe.add_argument("--sizes", default=None, help="small,large")
    pe.add_argument("--precisions", default=None)
    pe.add_argument("--threads", default=None)
    pe.add_argument("--repeats", type=int, default=None, help="alternations of the two sides (best of)")
    vk = sub.add_parser("vulkan", help="the medium column on arch=vulkan (lavapipe here: not a speed figure)")
    _common(vk)
    pp = sub.add_parser("pile", help="1,563-mass pile with contacts on and off (prints only)")
    pp.add_argument("--seconds", type=float, default=3.0)
    pp.add_argument("--precisions", default="f32")
    pp.add_argument("--threads", default="2")
    hc = sub.add_parser("_case")
    hc.add_argument("spec")
    hp = sub.add_parser("_pile_case")
    hp.add_argument("collisions", type=int)
    hp.add_argument("precision")
    hp.add_argument("threads", type=int)
    hp.add_argument("seconds", type=float)
    h = sub.add_parser("_core_case")
    h.add_argument("size")
    h.add_argument("precision")
    h.add_argument("threads", type=int)
    h.add_argument("seconds", type=float)
    return p


def normalize_argv(argv) -> list:
    """No subcommand (nothing, or options only) means ``all``."""
    argv = list(argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help")):
        argv = ["all"] + argv
    return argv


def main(argv=None) -> int:
    argv = normalize_argv(sys.argv[1:] if argv is None else argv)
    p = build_parser()
    a = p.parse_args(argv)
    if a.what == "_case":
        res = _run_spec(json.loads(a.spec))
        print(MARK + json.dumps(res, default=float), flush=True)
        return 0
    if a.what == "_core_case":
        print(json.dumps(run_core_case(a.size, a.precision, a.threads, a.seconds)))
        return 0
    if a.what == "_pile_case":
        print(json.dumps(run_pile_case(bool(a.collisions), a.precision, a.threads, a.seconds)))
        return 0
    if a.what == "pile":
        pile(a.seconds, _csv(a.precisions), _csv(a.threads, int))
        return 0
    cfg = QUICK if a.quick else FULL
    mach = machine()
    print(f"tcement bench {a.what}{' --quick' if a.quick else ''}: {mach['cpu']}, {mach['cores']} cores, "
          f"python {mach['python']}, taichi {mach['taichi']}, load {mach['loadavg_start']}", flush=True)
    t_start = time.perf_counter()
    todo = list(SECTIONS) if a.what == "all" else [a.what]
    if a.what == "all":
        skip = set(_csv(a.skip))
        todo = [s for s in todo if s not in skip]
    rows, summary, notes = [], {}, {}
    for section in todo:
        t0 = time.perf_counter()
        print(f"== {section}", flush=True)
        c = cfg[section]
        own = a.what == section
        if section == "core":
            rows += core(a.seconds or c["seconds"],
                         _csv(a.sizes) if own and a.sizes else c["sizes"],
                         _csv(a.precisions) if own and a.precisions else c["precisions"],
                         _csv(a.threads, int) if own and a.threads else c["threads"])
        elif section == "scaling":
            colls = ([v in ("on", "1", "true") for v in _csv(a.collisions)] if own and a.collisions
                     else c["collisions"])
            rows += scaling(a.seconds or c["seconds"],
                            _csv(a.sizes) if own and a.sizes else c["sizes"],
                            _csv(a.precisions) if own and a.precisions else c["precisions"],
                            _csv(a.threads, int) if own and a.threads else c["threads"], colls)
        elif section == "precision":
            durations = dict(c["durations"])
            scns = _csv(a.scenes) if own and a.scenes else c["scenes"]
            if own and a.duration:
                durations = {s: a.duration for s in scns}
            r, s = precision(scns, a.sizes if own and a.sizes else c["n_dt"],
                             _csv(a.precisions) if own and a.precisions else c["precisions"],
                             a.threads if own and a.threads else c["threads"], durations,
                             None if (own and a.precisions) else c.get("fracture_precisions"))
            rows += r
            summary.update({"precision": s})
        elif section == "scenes":
            r, n = scenes(a.seconds or c["seconds"], a.configs if own else None, c["standins"],
                          a.threads if own else None, c["overrides"])
            rows += r
            notes["scenes"] = n
        elif section == "links":
            r, sm = links(a.seconds or c["seconds"])
            rows += r
            summary.update(sm)
        elif section == "peers":
            from .bench_peers import peers

            r, sm, n = peers(a.seconds or c["seconds"],
                             _csv(a.sizes) if own and a.sizes else c["sizes"],
                             _csv(a.precisions) if own and a.precisions else c["precisions"],
                             _csv(a.threads, int) if own and a.threads else c["threads"],
                             a.repeats if own and a.repeats else c["repeats"])
            rows += r
            summary.update(sm)
            notes["peers"] = n
        elif section == "vulkan":
            r, n = vulkan(a.seconds or c["seconds"])
            rows += r
            notes["vulkan"] = n
        print(f"   ({section}: {time.perf_counter() - t0:.0f} s)", flush=True)
    total = time.perf_counter() - t_start
    mach["bench_wall_s"] = total
    print(f"total {total:.0f} s", flush=True)
    if a.what == "core" and getattr(a, "json", None):
        with open(a.json, "w") as fh:
            json.dump({"machine": mach, "rows": rows}, fh, indent=1, default=float)
    if not a.no_write:
        merge_and_write(a.out, rows, todo, summary, notes, a.quick, mach)
    return 0


if __name__ == "__main__":
    sys.exit(main())
