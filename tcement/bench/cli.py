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
``runs``       whole ``tcement run`` commands of the paper scenes in fresh processes: wall clock
               against stepping and its split; then a warm worker's sweep cells in one process.
``all``        (default) every section above, then the report.
``pile``       the 1,563-mass pile with contacts on and off (prints only).

Options (every section): ``--quick`` (small sizes, short times: a smoke run of ~1.5 min),
``--seconds S`` (measuring time per throughput case), ``--out DIR`` (default renders/bench),
``--no-write``; ``all --skip scaling,...``; per section ``--sizes``, ``--precisions``,
``--threads``; ``scaling --collisions off,on``; ``precision --scenes``, ``--duration``;
``scenes --configs DIR|GLOB``; ``runs --repeats``, ``--scenes``, ``--cells``. A full run is about
15 minutes on 2 cores.

Writes ``<out>/bench.json`` (machine + one row per measurement; sections run now replace their
old rows, others are kept), ``<out>/report.md`` (tables, targets next to the measured values)
and plots in ``<out>/`` (default ``renders/bench``). Rates count each link once per step.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from .cases import SCALING

SECTIONS = ("core", "scaling", "precision", "scenes", "links", "peers", "vulkan", "runs")
DEFAULT_OUT = os.path.join("renders", "bench")

# What one full run does (and what --quick shrinks it to).
FULL = {
    "core": {"sizes": ["small", "large"], "precisions": ["f32", "f64"], "threads": [1, 2], "seconds": 2.0},
    "scaling": {"sizes": list(SCALING), "precisions": ["f32", "f64"], "threads": [1, 2],
                "collisions": [False, True], "seconds": 1.5},
    "precision": {"scenes": ["hard", "elastic", "fracture"], "n_dt": {"elastic": 5, "fracture": 4},
                  "precisions": ["f32", "f64"], "threads": 2, "durations": {}},
    "scenes": {"seconds": 3.0, "standins": ["hexwall_standin_1563", "pile_1563_contacts", "pile_1563_nocontacts"],
               "overrides": []},
    "links": {"seconds": 3.0},
    "peers": {"sizes": ["small", "large"], "precisions": ["f32", "f64"], "threads": [1, 2], "seconds": 2.0,
              "repeats": 3},
    "vulkan": {"seconds": 3.0},
    "runs": {"repeats": 3, "scenes": ["column_breaks_in_three", "column_shatters", "wall_hexa", "wall_lego"],
             "cells": [1.02, 1.03, 1.04, 1.05]},
}
QUICK = {
    "core": {"sizes": ["small"], "precisions": ["f32", "f64"], "threads": [2], "seconds": 0.3},
    "scaling": {"sizes": ["1e3", "1e4"], "precisions": ["f32"], "threads": [2], "collisions": [False, True],
                "seconds": 0.3},
    "precision": {"scenes": ["hard", "elastic", "fracture"], "n_dt": 3, "precisions": ["f32", "f64"], "threads": 2,
                  "durations": {"elastic": 0.05, "fracture": 0.02}, "fracture_precisions": ["f64"]},
    "scenes": {"seconds": 0.3, "standins": ["hexwall_standin_1563"], "overrides": ["simulation.settle_time=0"]},
    "links": {"seconds": 0.3},
    "peers": {"sizes": ["small"], "precisions": ["f32"], "threads": [1, 2], "seconds": 0.3, "repeats": 1},
    "vulkan": {"seconds": 0.3},
    "runs": {"repeats": 1, "scenes": ["column_breaks_in_three"], "cells": [1.02, 1.05]},
}


# --------------------------------------------------------------------------- CLI
def _csv(s, typ=str):
    return [typ(v) for v in str(s).split(",") if v != ""]


def _threads(s):
    """A ``--threads`` list: counts, and ``auto`` (None: every core, execution chosen by finalize)."""
    return [None if v.strip() == "auto" else int(v) for v in str(s).split(",") if v.strip() != ""]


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
    c.add_argument("--threads", default=None, help="comma list, e.g. 1,2,auto (auto: execution chosen by finalize)")
    c.add_argument("--json", help="also write the rows to this JSON file")
    s = sub.add_parser("scaling", help="lattices of 1e3..1e6 masses, contacts on/off: cost per mass-step")
    _common(s)
    s.add_argument("--sizes", default=None, help=",".join(SCALING))
    s.add_argument("--precisions", default=None)
    s.add_argument("--threads", default=None)
    s.add_argument("--collisions", default=None, help="off,on")
    w = sub.add_parser("precision", help="work-precision: wall time against error for each step size")
    _common(w)
    w.add_argument("--scenes", default=None, help="hard,elastic,fracture")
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
    rn = sub.add_parser("runs", help="whole `tcement run` commands of the paper scenes: wall clock against "
                                     "stepping, and a warm worker's sweep cells")
    _common(rn)
    rn.add_argument("--repeats", type=int, default=None, help="runs of each scene (best of)")
    rn.add_argument("--scenes", default=None, help="comma list of configs/<name>.yaml")
    rn.add_argument("--cells", default=None, help="cement.peak_ratio of each warm cell (comma list; 'none': no cells)")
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
    from . import sections as S

    if a.what == "_case":
        from .runner import MARK, run_spec

        res = run_spec(json.loads(a.spec))
        print(MARK + json.dumps(res, default=float), flush=True)
        return 0
    if a.what == "_core_case":
        print(json.dumps(S.run_core_case(a.size, a.precision, a.threads, a.seconds)))
        return 0
    if a.what == "_pile_case":
        print(json.dumps(S.run_pile_case(bool(a.collisions), a.precision, a.threads, a.seconds)))
        return 0
    if a.what == "pile":
        S.pile(a.seconds, _csv(a.precisions), _csv(a.threads, int))
        return 0
    cfg = QUICK if a.quick else FULL
    from .machine import machine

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
            rows += S.core(a.seconds or c["seconds"],
                           _csv(a.sizes) if own and a.sizes else c["sizes"],
                           _csv(a.precisions) if own and a.precisions else c["precisions"],
                           _threads(a.threads) if own and a.threads else c["threads"])
        elif section == "scaling":
            colls = ([v in ("on", "1", "true") for v in _csv(a.collisions)] if own and a.collisions
                     else c["collisions"])
            rows += S.scaling(a.seconds or c["seconds"],
                              _csv(a.sizes) if own and a.sizes else c["sizes"],
                              _csv(a.precisions) if own and a.precisions else c["precisions"],
                              _csv(a.threads, int) if own and a.threads else c["threads"], colls)
        elif section == "precision":
            durations = dict(c["durations"])
            scns = _csv(a.scenes) if own and a.scenes else c["scenes"]
            if own and a.duration:
                durations = {s: a.duration for s in scns}
            r, s = S.precision(scns, a.sizes if own and a.sizes else c["n_dt"],
                               _csv(a.precisions) if own and a.precisions else c["precisions"],
                               a.threads if own and a.threads else c["threads"], durations,
                               None if (own and a.precisions) else c.get("fracture_precisions"))
            rows += r
            summary.update({"precision": s})
        elif section == "scenes":
            r, n = S.scenes(a.seconds or c["seconds"], a.configs if own else None, c["standins"],
                            a.threads if own else None, c["overrides"])
            rows += r
            notes["scenes"] = n
        elif section == "links":
            r, sm = S.links(a.seconds or c["seconds"])
            rows += r
            summary.update(sm)
        elif section == "peers":
            from .peers import peers

            r, sm, n = peers(a.seconds or c["seconds"],
                             _csv(a.sizes) if own and a.sizes else c["sizes"],
                             _csv(a.precisions) if own and a.precisions else c["precisions"],
                             _csv(a.threads, int) if own and a.threads else c["threads"],
                             a.repeats if own and a.repeats else c["repeats"])
            rows += r
            summary.update(sm)
            notes["peers"] = n
        elif section == "vulkan":
            r, n = S.vulkan(a.seconds or c["seconds"])
            rows += r
            notes["vulkan"] = n
        elif section == "runs":
            from .runs import runs

            cells = c["cells"]
            if own and a.cells:
                cells = [] if a.cells == "none" else _csv(a.cells, float)
            r, sm = runs(a.repeats if own and a.repeats else c["repeats"],
                         _csv(a.scenes) if own and a.scenes else c["scenes"], cells)
            rows += r
            summary.update(sm)
        print(f"   ({section}: {time.perf_counter() - t0:.0f} s)", flush=True)
    total = time.perf_counter() - t_start
    mach["bench_wall_s"] = total
    print(f"total {total:.0f} s", flush=True)
    if a.what == "core" and getattr(a, "json", None):
        with open(a.json, "w") as fh:
            json.dump({"machine": mach, "rows": rows}, fh, indent=1, default=float)
    if not a.no_write:
        from .results import merge_and_write

        merge_and_write(a.out, rows, todo, summary, notes, a.quick, mach)
    return 0


if __name__ == "__main__":
    sys.exit(main())