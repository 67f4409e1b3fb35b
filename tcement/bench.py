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


def build_pile(collisions: bool, precision: str = "f32"):
    """30 triple hexagonal atoms side by side in 3 layers on the ground + a pendulum: 1,563 masses
    (the hexa wall's count). Contacts between atoms with ``collisions``; ground always."""
    import tcement as tc

    atom = tc.atoms.hex_triple()
    ext = atom.positions.max(0) - atom.positions.min(0)
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=0.01)
    mesh = atom.mesh
    for k in range(30):
        i, j, l = k % 5, (k // 5) % 2, k // 10
        b.add_atom(atom, position=(i * (ext[0] + mesh), j * (ext[1] + mesh), 0.005 + l * (ext[2] + mesh)))
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0)
    if collisions:
        b.enable_collisions(tc.ViscoElasticBuffer(stiffness=1e4, threshold=0.01, damping=1.0))
    b.add_pendulum(pivot=(0.0, -0.3, 0.5), bob_mass=5.0, length=0.45, angle=0.5, plane="yz", bob_radius=0.02)
    return b


def run_pile_case(collisions: bool, precision: str, threads: int, seconds: float = 3.0) -> dict:
    b = build_pile(collisions, precision)
    dt = 0.9 * b.max_stable_dt()
    sim = b.finalize(dt=dt, precision=precision, threads=threads)
    t0 = time.perf_counter()
    sim.step(sim.solver.fused * 3)
    compile_s = time.perf_counter() - t0
    steps = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        sim.step(sim.solver.fused * 20)
        steps += sim.solver.fused * 20
    sim.positions()
    el = time.perf_counter() - t0
    sps = steps / el
    return {"case": "pile_1563_" + ("contacts" if collisions else "nocontacts"), "masses": sim.mass_count,
            "links": sim.link_count, "precision": precision, "threads": threads, "dt": dt, "steps": steps,
            "wall_s": el, "compile_s": compile_s, "steps_per_s": sps, "mass_steps_per_s": sps * sim.mass_count,
            "link_steps_per_s": sps * sim.link_count, "realtime_factor": sps * dt, **sim.stats()}


def pile(seconds: float = 3.0, precisions=("f32",), threads=(2,)):
    rows = []
    for coll in (True, False):
        for prec in precisions:
            for th in threads:
                out = subprocess.run([sys.executable, "-m", "tcement.bench", "_pile_case", str(int(coll)), prec,
                                      str(th), str(seconds)], capture_output=True, text=True, check=True)
                row = json.loads(out.stdout.strip().splitlines()[-1])
                rows.append(row)
                print(f"{row['case']:22s} {row['masses']} masses {prec} {th} thr: {row['steps_per_s']:8.0f} steps/s "
                      f"dt={row['dt']:.3g} s real-time x{row['realtime_factor']:.2f} "
                      f"grid rebuilds {row['grid_rebuilds']}", flush=True)
    return rows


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
    pp = sub.add_parser("pile", help="1,563-mass pile with contacts on and off")
    pp.add_argument("--seconds", type=float, default=3.0)
    pp.add_argument("--precisions", default="f32")
    pp.add_argument("--threads", default="2")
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
    a = p.parse_args(argv)
    if a.what == "_core_case":
        print(json.dumps(run_core_case(a.size, a.precision, a.threads, a.seconds)))
        return 0
    if a.what == "_pile_case":
        print(json.dumps(run_pile_case(bool(a.collisions), a.precision, a.threads, a.seconds)))
        return 0
    if a.what == "pile":
        pile(a.seconds, a.precisions.split(","), [int(t) for t in a.threads.split(",")])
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
