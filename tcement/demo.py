"""``make demo``: the main job. Renders the medium-cement column when the scene and renderer are
available; until then, a short headless run of a clamped lattice beam sagging under gravity."""

from __future__ import annotations

import sys
import time

import numpy as np


def beam_demo() -> int:
    import tcement as tc
    from tcement.lattice import cubic_lattice

    pos, pairs = cubic_lattice(20, 3, 3, spacing=0.01)
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=1e-3)
    fixed = pos[:, 0] < 1e-9
    b.add_masses(pos + np.array([0.0, 0.0, 0.5]), 0.01, fixed=fixed)
    b.add_links(pairs, tc.ViscoElastic(stiffness=2000.0, damping=0.02))
    probe = b.finalize(dt=1e-5, precision="f64")
    dt = 0.5 * probe.max_stable_dt()
    probe.close()
    sim = b.finalize(dt=dt, precision="f64")
    t0 = time.perf_counter()
    sim.step(int(round(0.5 / dt)))
    wall = time.perf_counter() - t0
    x = sim.positions()
    tip = x[pos[:, 0] > pos[:, 0].max() - 1e-9, 2].mean() - 0.5 - 0.01
    e = sim.energy()
    print(f"clamped beam: {sim.mass_count} masses, {sim.link_count} links, dt={dt:.3g} s, "
          f"{sim.steps} steps in {wall:.2f} s ({sim.steps / wall:.0f} steps/s)")
    print(f"tip sag after {sim.time:.2f} s: {tip * 1000:.2f} mm; energy {e['total']:.4f} J")
    return 0


def main() -> int:
    return beam_demo()


if __name__ == "__main__":
    sys.exit(main())
