"""``python -m tcement.profile [--out renders/cement_profile]``: the cement link's force profile.

Samples one cement link over distance twice, from the closed-form zone formulas and as measured
from the Taichi kernel (one Verlet step of a mass next to a fixed one, F = m (X1 - 2 X0 + X-1)/T^2),
and writes ``profile.csv`` (d/d0, zone, formula N, kernel N, energy J) and ``profile.png``.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

import numpy as np

from . import links as L

DEFAULT = dict(stiffness=500.0, compression_stiffness=800.0, repulsion_stiffness=60.0, peak_ratio=1.02,
               break_ratio=1.05, free_ratio=1.09)


def zone_of(d, d0, dbreak, dfree):
    return np.where(d < d0, 1, np.where(d < dbreak, 2, np.where(d < dfree, 3, 4)))


def measure_kernel(d, d0, params, precision="f64"):
    """Force (N, > 0 repulsive) the kernel applies at each distance in ``d``."""
    import tcement as tc

    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    m, dt = 0.01, 1e-4
    for k, dk in enumerate(d):
        i = b.add_mass((dk, 0.1 * k, 0.0), mass=m)
        j = b.add_mass((0.0, 0.1 * k, 0.0), mass=1.0, fixed=True)
        b.add_link(i, j, tc.Cement(**params), rest_length=d0)
    sim = b.finalize(dt=dt, precision=precision, check_stability=False)
    x0 = sim.positions()
    sim.step(1)
    return m * (sim.positions()[0::2, 0] - x0[0::2, 0]) / dt ** 2


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tcement.profile", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default=os.path.join("renders", "cement_profile"), help="output folder")
    p.add_argument("--d0", type=float, default=0.01, help="rest length d0 (m)")
    p.add_argument("--samples", type=int, default=400)
    a = p.parse_args(argv)
    c = L.Cement(**DEFAULT)
    d0 = a.d0
    args = (d0, c.stiffness, c.kc, c.kr, c.peak_ratio * d0, c.break_ratio * d0, c.free_ratio * d0)
    d = np.linspace(0.985 * d0, 1.11 * d0, a.samples)
    f_formula = L.cement_force(d, *args)
    f_kernel = measure_kernel(d, d0, DEFAULT)
    energy = L.cement_energy(d, *args)
    zone = zone_of(d, d0, args[5], args[6])
    os.makedirs(a.out, exist_ok=True)
    csv_path = os.path.join(a.out, "profile.csv")
    with open(csv_path + ".partial", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["d_over_d0", "zone", "force_formula_N", "force_kernel_N", "energy_J"])
        for row in zip(d / d0, zone, f_formula, f_kernel, energy):
            w.writerow([f"{row[0]:.6f}", int(row[1]), f"{row[2]:.9g}", f"{row[3]:.9g}", f"{row[4]:.9g}"])
    os.replace(csv_path + ".partial", csv_path)
    err = float(np.max(np.abs(f_kernel - f_formula)))
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.5), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(111)
    ax.axhline(0, color="0.6", lw=0.8)
    ax.plot(d / d0, f_formula, color="k", lw=1.5, label="zone formulas")
    ax.plot(d / d0, f_kernel, ".", ms=3, color="tab:orange", label="Taichi kernel (measured)")
    for r, name in ((1.0, "d0"), (c.peak_ratio, "d_peak"), (c.break_ratio, "d_break"), (c.free_ratio, "d_free")):
        ax.axvline(r, color="0.8", ls="--", lw=0.8)
        ax.text(r, ax.get_ylim()[1] * 0.9, name, rotation=90, va="top", ha="right", fontsize=8)
    ax.set_xlabel("d / d0")
    ax.set_ylabel("force along u (N, > 0 repulsive)")
    ax.set_title("Cement link profile: 1 buffer, 2 cohesion, 3 small repulsion, 4 free")
    ax.legend(loc="lower right")
    png = os.path.join(a.out, "profile.png")
    fig.savefig(png + ".partial.png")
    os.replace(png + ".partial.png", png)
    print(f"wrote {csv_path} and {png}; max |kernel - formula| = {err:.3g} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
