"""Benchmarks (``python -m tcement.bench`` / ``tcement bench``). Not tests: nothing here asserts.

``core``: the reference lattice of the performance targets (spacing 1 cm, 10 g masses,
k = 1000 N/m, undamped, no gravity, T = 1e-4 s, axis + body-diagonal links), 10x10x16 and
40x40x40, f32 and f64, 1 and 2 threads. Reports steps/s, mass-steps/s and link-steps/s
(each link counted once per step).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

LATTICES = {"small": (10, 10, 16), "large": (40, 40, 40)}


def run_core_case(size: str, precision: str, threads: int, seconds: float = 2.0) -> dict:
    """One measurement in this process (Taichi initialised with ``threads``)."""
    import tcement as tc
    from tcement.lattice import cubic_lattice

    pos, pairs = cubic_lattice(*LATTICES[size])
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_masses(pos, 0.01)
    b.add_links(pairs, tc.ViscoElastic(stiffness=1000.0, damping=0.0))
    rng = np.random.default_rng(0)
    b.set_positions(np.arange(len(pos)), pos + rng.normal(0, 1e-4, pos.shape))
    sim = b.finalize(dt=1e-4, precision=precision, threads=threads)
    t0 = time.perf_counter()
    sim.step(sim.solver.fused * 3)  # compile + warm up
    compile_s = time.perf_counter() - t0
    n = sim.solver.fused * 10
    steps = 0
    t0 = time.perf_counter()
    while True:
        sim.step(n)
        steps += n
        el = time.perf_counter() - t0
        if el > seconds:
            break
    sim.positions()  # sync
    el = time.perf_counter() - t0
    sps = steps / el
    return {
        "case": f"core_{size}", "masses": int(len(pos)), "links": int(len(pairs)),
        "precision": precision, "threads": threads, "dt": 1e-4, "steps": steps,
        "wall_s": el, "compile_s": compile_s, "steps_per_s": sps,
        "mass_steps_per_s": sps * len(pos), "link_steps_per_s": sps * len(pairs),
    }


def core(seconds: float = 2.0, sizes=("small", "large"), precisions=("f32", "f64"), threads=(1, 2)):
    """Run every core case in a fresh subprocess (one Taichi init per thread count)."""
    rows = []
    for size in sizes:
        for prec in precisions:
            for th in threads:
                out = subprocess.run(
                    [sys.executable, "-m", "tcement.bench", "_core_case", size, prec, str(th), str(seconds)],
                    capture_output=True, text=True, check=True)
                row = json.loads(out.stdout.strip().splitlines()[-1])
                rows.append(row)
                print(f"{row['case']:11s} {row['masses']:7d} masses {row['links']:7d} links {prec} "
                      f"{th} thr: {row['steps_per_s']:10.0f} steps/s "
                      f"{row['link_steps_per_s'] / 1e6:7.1f} M link-steps/s "
                      f"{row['mass_steps_per_s'] / 1e6:7.1f} M mass-steps/s", flush=True)
    return rows


def machine() -> dict:
    return {"machine": platform.machine(), "processor": platform.processor(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "date": time.strftime("%Y-%m-%d")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="tcement bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what")
    c = sub.add_parser("core", help="reference lattices: steps/s and link-steps/s")
    c.add_argument("--seconds", type=float, default=2.0, help="measuring time per case (s)")
    c.add_argument("--sizes", default="small,large")
    c.add_argument("--precisions", default="f32,f64")
    c.add_argument("--threads", default="1,2")
    c.add_argument("--json", help="write the rows to this JSON file")
    h = sub.add_parser("_core_case")
    h.add_argument("size")
    h.add_argument("precision")
    h.add_argument("threads", type=int)
    h.add_argument("seconds", type=float)
    a = p.parse_args(argv)
    if a.what == "_core_case":
        print(json.dumps(run_core_case(a.size, a.precision, a.threads, a.seconds)))
        return 0
    if a.what in (None, "core"):
        if a.what is None:
            a = p.parse_args(["core"])
        rows = core(a.seconds, a.sizes.split(","), a.precisions.split(","),
                    [int(t) for t in a.threads.split(",")])
        if a.json:
            with open(a.json, "w") as fh:
                json.dump({"machine": machine(), "rows": rows}, fh, indent=1)
        return 0
    return 1


if __name__ == "__main__":
    sys.exit(main())
