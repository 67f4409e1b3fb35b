"""LAMMPS side by side (``tcement bench peers``): the reference lattice of ``bench core`` as
harmonic bonds in LAMMPS, in the same run as tcement's own lattice, alternating the two sides.

The optional extra ``peers`` installs LAMMPS from PyPI (``pip install -e '.[peers]'``); its
shared libraries (MPICH) live in ``<venv>/lib``, so each LAMMPS case runs in a subprocess with
``LD_LIBRARY_PATH`` pointing there. Without the extra the section is skipped with a one-line
reason. Both sides run the same network: 1 cm cubic lattice, 10 g masses, axis and body-diagonal
springs of 1000 N/m at their lattice rest lengths, positions jittered by 0.1 mm, no gravity,
T = 1e-4 s, velocity Verlet (LAMMPS ``fix nve``) against position Verlet (tcement). LAMMPS's
harmonic bond energy is ``K (r - r0)^2``, so ``K = k / 2``. Threads: LAMMPS's OPENMP package
(``-sf omp -pk omp N``), tcement's runtime threads (1 runs serial). A ratio compares the best of
1 and 2 threads on each side, each the best of its repeats.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from .cases import LATTICES
from .runner import mega, record

MARK = "PEERS_JSON "


def lammps_available() -> str | None:
    """None when LAMMPS runs here, else a one-line reason."""
    try:
        import importlib.util

        if importlib.util.find_spec("lammps") is None:
            return "LAMMPS is not installed (pip install -e '.[peers]')"
    except (ImportError, ValueError):
        return "LAMMPS is not installed (pip install -e '.[peers]')"
    res = _subprocess({"probe": True}, timeout=120)
    if "failed" in res:
        return f"LAMMPS does not start: {res['failed']}"
    return None


def _env() -> dict:
    env = dict(os.environ)
    lib = str(Path(sys.prefix) / "lib")
    env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def _subprocess(spec: dict, timeout: float = 900.0) -> dict:
    cmd = [sys.executable, "-m", "tcement.bench.peers", json.dumps(spec)]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=_env())
    except subprocess.TimeoutExpired:
        return {"failed": f"timed out after {timeout:.0f} s"}
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith(MARK)]
    if out.returncode != 0 or not lines:
        tail = (out.stderr or out.stdout).strip().splitlines()[-3:]
        return {"failed": f"exit {out.returncode}: " + " | ".join(tail)}
    return json.loads(lines[-1][len(MARK):])


def lammps_lattice(shape, threads: int, seconds: float, precision_note: str = "f64") -> dict:
    """Run the reference lattice in LAMMPS in this process; returns steps/s and link-steps/s."""
    from lammps import lammps

    from ..lattice import cubic_lattice
    from .cases import DT, MASS, SPACING, STIFFNESS

    nx, ny, nz = (int(v) for v in shape)
    pos, pairs = cubic_lattice(nx, ny, nz, spacing=SPACING)
    rest = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    btype = np.where(rest < 1.5 * SPACING, 1, 2)
    rng = np.random.default_rng(0)
    x = pos + rng.normal(0.0, 1e-4, pos.shape)
    n = len(x)
    lo = x.min(0) - SPACING
    hi = x.max(0) + SPACING
    lines = ["LAMMPS data file: tcement reference lattice", "", f"{n} atoms", f"{len(pairs)} bonds",
             "1 atom types", "2 bond types", "",
             f"{lo[0]:.9g} {hi[0]:.9g} xlo xhi", f"{lo[1]:.9g} {hi[1]:.9g} ylo yhi",
             f"{lo[2]:.9g} {hi[2]:.9g} zlo zhi", "", "Masses", "", f"1 {MASS}", "", "Atoms # bond", ""]
    lines += [f"{i + 1} 1 1 {p[0]:.12g} {p[1]:.12g} {p[2]:.12g}" for i, p in enumerate(x)]
    lines += ["", "Bonds", ""]
    lines += [f"{k + 1} {t} {a + 1} {b + 1}" for k, ((a, b), t) in enumerate(zip(pairs, btype))]
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "lattice.data")
        with open(data, "w") as fh:
            fh.write("\n".join(lines) + "\n")
        args = ["-log", "none", "-screen", "none", "-nocite", "-sf", "omp", "-pk", "omp", str(int(threads))]
        L = lammps(cmdargs=args)
        for c in ["units si", "atom_style bond", "boundary s s s", "atom_modify map array",
                  f"read_data {data}", "pair_style zero 0.0001", "pair_coeff * *",
                  "bond_style harmonic", f"bond_coeff 1 {STIFFNESS / 2} {SPACING}",
                  f"bond_coeff 2 {STIFFNESS / 2} {SPACING * np.sqrt(3.0)}",
                  "special_bonds lj/coul 1.0 1.0 1.0", f"comm_modify cutoff {3 * SPACING}",
                  "neighbor 0.001 bin", "neigh_modify every 1000 delay 1000 check yes",
                  "fix integrate all nve", f"timestep {DT}", "thermo 0", "run 200"]:
            L.command(c)
        t0 = time.perf_counter()
        L.command("run 200 pre no post no")
        one = max(time.perf_counter() - t0, 1e-6) / 200
        steps = max(200, int(seconds / one))
        t0 = time.perf_counter()
        L.command(f"run {steps} pre no post no")
        wall = time.perf_counter() - t0
        L.close()
    sps = steps / wall
    return {"side": "lammps", "case": "lammps_{}x{}x{}".format(nx, ny, nz), "masses": n, "links": int(len(pairs)),
            "threads": int(threads), "precision": precision_note, "steps": steps, "wall_s": wall,
            "steps_per_s": sps, "link_steps_per_s": sps * len(pairs)}


def _best(rows):
    ok = [r for r in rows if r and "failed" not in r]
    return max(ok, key=lambda r: r["link_steps_per_s"]) if ok else None


def peers(seconds: float = 2.0, sizes=("small", "large"), precisions=("f32", "f64"), threads=(1, 2),
          repeats: int = 3):
    """The side-by-side section: rows for both sides and the ratios; (rows, summary, notes)."""
    why = lammps_available()
    if why is not None:
        print(f"  peers skipped: {why}", flush=True)
        return [], {}, [f"skipped: {why}"]
    rows, ratios = [], {}
    for size in sizes:
        shape = LATTICES[size]
        ours = {p: [] for p in precisions}
        theirs = []
        for rep in range(repeats):  # alternate the two sides: the machine may be noisy
            for prec in precisions:
                for th in threads:
                    spec = {"kind": "lattice", "shape": list(shape), "precision": prec, "threads": int(th),
                            "collisions": False, "seconds": float(seconds), "case": f"peers_{size}"}
                    r = record("peers", spec, rows)
                    if r is not None:
                        r.update(side="tcement", repeat=rep)
                        ours[prec].append(r)
            for th in threads:
                r = _subprocess({"shape": list(shape), "threads": int(th), "seconds": float(seconds)})
                if "failed" in r:
                    print(f"  FAILED lammps {size} {th} thr: {r['failed']}", flush=True)
                    continue
                r.update(section="peers", repeat=rep, size=size)
                rows.append(r)
                theirs.append(r)
                print(f"  lammps  {size} {th} thr: {mega(r['link_steps_per_s'])} link-steps/s", flush=True)
        lb = _best(theirs)
        for prec in precisions:
            ob = _best(ours[prec])
            if ob is None or lb is None:
                continue
            ratio = ob["link_steps_per_s"] / lb["link_steps_per_s"]
            ratios[f"{size}_{prec}"] = {"masses": ob["masses"], "tcement": ob["link_steps_per_s"],
                                        "tcement_threads": ob["threads"], "tcement_execution": ob.get("execution"),
                                        "lammps": lb["link_steps_per_s"], "lammps_threads": lb["threads"],
                                        "ratio": ratio}
            print(f"  {size} {prec}: tcement {mega(ob['link_steps_per_s'])} ({ob['threads']} thr, "
                  f"{ob.get('execution')}) / LAMMPS {mega(lb['link_steps_per_s'])} ({lb['threads']} thr) = "
                  f"{ratio:.2f}x", flush=True)
    return rows, {"peers": ratios}, []


def main(argv=None) -> int:
    spec = json.loads((sys.argv[1:] if argv is None else argv)[0])
    if spec.get("probe"):
        from lammps import lammps

        L = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        res = {"version": L.version(), "omp": bool(L.has_package("OPENMP"))}
        L.close()
    else:
        res = lammps_lattice(spec["shape"], spec["threads"], spec["seconds"])
    print(MARK + json.dumps(res, default=float), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
