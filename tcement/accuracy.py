"""Hard cases for the precision of the integrator: small scenes with closed-form or f64 answers.

Single precision is where position Verlet is fragile: its textbook form adds a step's gravity,
T^2 g (about 1e-7 m at T = 1e-4 s), to positions whose f32 rounding step is of that size. These
scenes measure what is left of the physics in each precision and time step; the tests
(tests/test_precision.py) hold f32 to f64 on every one, and ``tcement bench precision`` reports
the errors beside the stepping speed.

Each ``*_scene()`` returns ``(builder, info)``; ``info`` names the masses to measure.
:func:`hard_cases` runs them all and returns one row per (case, precision, T).
"""

from __future__ import annotations

import time

import numpy as np

#: Drop heights of the falls (m) and pivot heights of the pendulums (m).
HEIGHTS = (0.1, 0.5, 2.0, 10.0)
PIVOTS = (0.5, 1.0, 2.0, 5.0)
G = 9.81


def fall_scene():
    """One free mass at each of HEIGHTS, at rest, far apart (no interactions)."""
    import tcement as tc

    b = tc.SceneBuilder(gravity=(0.0, 0.0, -G))
    ids = [b.add_mass((2.0 * k, 0.0, h), mass=1.0) for k, h in enumerate(HEIGHTS)]
    return b, {"masses": np.array(ids)}


def pendulum_scene(length: float = 0.5, bob_mass: float = 5.0, angle_deg: float = 60.0):
    """A pendulum per pivot height of PIVOTS: fixed pivot, bob on a stiff visco-elastic rod
    (the builder's destroyer rod: 1e-4 stretch per 5 g of load), released at rest."""
    import tcement as tc

    b = tc.SceneBuilder(gravity=(0.0, 0.0, -G))
    a = np.radians(angle_deg)
    k = 5.0 * bob_mass * G / (1e-4 * length)
    bobs, start = [], []
    for n, h in enumerate(PIVOTS):
        piv = np.array([3.0 * n, 0.0, h])
        pos = piv + length * np.array([-np.sin(a), 0.0, -np.cos(a)])
        p = b.add_mass(piv, mass=1.0, fixed=True)
        q = b.add_mass(pos, mass=bob_mass)
        b.add_link(p, q, tc.ViscoElastic(stiffness=k, damping=0.0))
        bobs.append(q)
        start.append(pos)
    return b, {"bobs": np.array(bobs), "bob_start": np.array(start)}


def oscillator_scene(distance: float = 10.0, amplitude: float = 1e-3, stiffness: float = 1e3,
                     mass: float = 1.0, rest: float = 0.1):
    """A mass on a spring to a fixed mass ``distance`` m from the origin along x, released
    ``amplitude`` m from rest (no gravity): the motion is 1 mm, the positions 10 m."""
    import tcement as tc

    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    p = b.add_mass((distance, 0.0, 0.0), mass=1.0, fixed=True)
    q = b.add_mass((distance + rest + amplitude, 0.0, 0.0), mass=mass)
    b.add_link(p, q, tc.ViscoElastic(stiffness=stiffness, damping=0.0), rest_length=rest)
    return b, {"mass": q, "rest_x": distance + rest, "amplitude": amplitude,
               "omega": float(np.sqrt(stiffness / mass))}


def resting_scene(mesh: float = 0.02, mass: float = 0.05, ground_k: float = 2e4, ground_z: float = 4.0,
                  drop: float = 1e-3):
    """A cube atom (8 masses) dropped from ``drop`` m onto a damped ground bumper. At rest each
    of its 4 lower masses carries a quarter of its weight: it sinks ``2 m g / k`` below the
    ground's height (the bumper's static balance; the radius is 0 without collisions)."""
    import tcement as tc

    b = tc.SceneBuilder(gravity=(0.0, 0.0, -G), medium_damping=0.05)
    b.add_atom(tc.atoms.cube(mesh=mesh, mass=mass, damping=0.5), position=(0.0, 0.0, drop))
    b.add_ground(height=0.0, stiffness=ground_k, damping=ground_z)
    x = b.positions()
    lower = np.nonzero((x[:, 2] < drop + 0.5 * mesh) & ~b.fixed())[0]
    total = mass * 8
    return b, {"masses": lower, "contact_height": 0.0, "sink": total / 4 * G / ground_k}


def _measure(case: str, precision: str, dt: float):
    """(error, what the error is relative to, wall time s) of one case."""
    if case == "fall":
        b, info = fall_scene()
        duration = 0.1
    elif case == "pendulum":
        b, info = pendulum_scene()
        duration = 0.2
    elif case == "oscillator":
        b, info = oscillator_scene()
        duration = 2.0
    else:
        b, info = resting_scene()
        duration = 1.5
    sim = b.finalize(dt=dt, precision=precision, execution="serial")
    n = int(round(duration / dt))
    t0 = time.perf_counter()
    sim.step(n)
    wall = time.perf_counter() - t0
    x = sim.positions()
    sim.close()
    return b, info, x, wall, n


def hard_cases(precisions=("f32", "f64"), steps=(1e-4, 5e-5, 2.5e-5),
               cases=("fall", "pendulum", "oscillator", "resting")) -> list:
    """Run every case in each precision and time step; one dict a row: ``case``, ``detail``
    (height, pivot), ``precision``, ``dt``, ``error`` (relative to f64 at the same T, or to the
    closed form for ``resting``), ``reference`` (what it is relative to), ``steps_per_s``."""
    rows = []
    for case in cases:
        for dt in steps:
            got = {p: _measure(case, p, dt) for p in sorted(set(precisions) | {"f64"})}
            b, info, x64, _, n = got["f64"]
            for p in precisions:
                _, _, x, wall, _ = got[p]
                sps = n / max(wall, 1e-9)
                base = {"case": case, "precision": p, "dt": dt, "steps_per_s": sps, "masses": b.mass_count,
                        "links": b.link_count, "threads": 1, "link_steps_per_s": sps * b.link_count}
                if case == "fall":
                    ids = info["masses"]
                    fell, fell64 = np.asarray(HEIGHTS) - x[ids, 2], np.asarray(HEIGHTS) - x64[ids, 2]
                    for h, a, r in zip(HEIGHTS, fell, fell64):
                        rows.append(dict(base, detail=f"from {h:g} m", error=float(a / r - 1.0),
                                         reference="distance fallen in f64"))
                elif case == "pendulum":
                    bobs = info["bobs"]
                    moved = np.linalg.norm(x64[bobs] - info["bob_start"], axis=1)
                    err = np.linalg.norm(x[bobs] - x64[bobs], axis=1) / moved
                    for h, e in zip(PIVOTS, err):
                        rows.append(dict(base, detail=f"pivot {h:g} m up", error=float(e),
                                         reference="bob's distance to f64 / its path"))
                elif case == "oscillator":
                    m = info["mass"]
                    rows.append(dict(base, detail="1 mm at 10 m", reference="distance to f64 / amplitude",
                                     error=float(np.linalg.norm(x[m] - x64[m]) / info["amplitude"])))
                else:
                    sink = info["contact_height"] - x[info["masses"], 2]
                    rows.append(dict(base, detail="cube on the ground", reference="sink / (m g / k)",
                                     error=float(np.max(np.abs(sink / info["sink"] - 1.0)))))
    return rows


__all__ = ["HEIGHTS", "PIVOTS", "fall_scene", "pendulum_scene", "oscillator_scene", "resting_scene",
           "hard_cases"]
