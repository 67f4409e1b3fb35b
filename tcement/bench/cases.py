"""In-process benchmark cases (``tcement bench`` runs each in its own subprocess; tests call them
directly). Every runner returns plain dicts (rows of ``bench.json``); nothing here asserts.

* :func:`lattice_case`: a cubic lattice (axis + body-diagonal links, 1 cm spacing, 10 g masses,
  k = 1000 N/m, undamped, no gravity, T = 1e-4 s), with collisions optionally on (the lattice
  is cut into cubes of ``block``^3 masses, each a separate atom, so every mass near a block face
  has contact candidates in the grid). Steps/s, mass-steps/s, link-steps/s, peak memory.
* :func:`scene_case`: a paper scene from a YAML config (``tcement.config`` / ``tcement.scenes``)
  or a stand-in built here, stepped at its configured time step: the real-time factor.
* :func:`work_precision`: speed against error for one test scene (``elastic`` or ``fracture``):
  every step size from the stability bound down by factors of 2, each precision, against a
  float64 reference at a step 4x smaller than the smallest.
"""

from __future__ import annotations

import math
import os
import resource
import time

import numpy as np

SPACING = 0.01  # m
MASS = 0.01  # kg
STIFFNESS = 1000.0  # N/m
DT = 1e-4  # s
#: The reference lattices of ``bench core`` (and ``peers``) and of ``bench scaling`` (nx, ny, nz).
LATTICES = {"small": (10, 10, 16), "large": (40, 40, 40)}
SCALING = {"1e3": (10, 10, 10), "1e4": (20, 20, 25), "1e5": (40, 50, 50), "1e6": (100, 100, 100)}


# --------------------------------------------------------------------------- memory
def peak_rss_bytes() -> int:
    """Peak resident set size of this process so far (bytes; Linux reports KiB)."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(r) * (1 if os.uname().sysname == "Darwin" else 1024)


def current_rss_bytes() -> int:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


# --------------------------------------------------------------------------- timing
def has_contacts(sim) -> bool:
    env = sim.solver.env
    return bool(env is not None and env.active and env.has_contacts)


def warm_up(sim, all_variants: bool = True) -> float:
    """Compile the step kernel before timing (``Solver.compile_kernels``; one kernel per scene,
    the contact grid's check and rebuild included); returns the seconds it took.
    ``all_variants`` is kept for callers of the old three-kernel solver."""
    t0 = time.perf_counter()
    sim.solver.compile_kernels()
    return time.perf_counter() - t0


def measure(sim, seconds: float, target_call_s: float = 0.05, min_calls: int = 2,
            all_variants: bool | None = None) -> dict:
    """Warm up (compile) then step ``sim`` for about ``seconds`` of wall time in calls of a
    multiple of the fused step count sized to ~``target_call_s`` each. Returns steps, wall_s,
    compile_s, steps_per_s. ``all_variants`` (default: when contacts are on) see :func:`warm_up`."""
    fused = sim.solver.fused
    compile_s = warm_up(sim, has_contacts(sim) if all_variants is None else all_variants)
    t0 = time.perf_counter()
    sim.step(fused)
    one = max(time.perf_counter() - t0, 1e-7)
    chunk = fused * max(1, int(target_call_s / one))
    steps = 0
    calls = 0
    t0 = time.perf_counter()
    while True:
        sim.step(chunk)
        steps += chunk
        calls += 1
        if calls >= min_calls and time.perf_counter() - t0 >= seconds:
            break
    sim.positions()  # sync (step already reads the blow-up flag back)
    wall = time.perf_counter() - t0
    return {"steps": steps, "wall_s": wall, "compile_s": compile_s, "steps_per_s": steps / wall}


def _rates(row: dict) -> dict:
    sps = row["steps_per_s"]
    row["mass_steps_per_s"] = sps * row["masses"]
    row["link_steps_per_s"] = sps * row["links"]
    row["ns_per_mass_step"] = 1e9 / row["mass_steps_per_s"] if row["mass_steps_per_s"] else None
    return row


# --------------------------------------------------------------------------- lattices
def lattice_builder(shape, collisions: bool = False, block: int = 5, seed: int = 0):
    """The reference lattice of ``shape`` (nx, ny, nz) as a SceneBuilder, positions jittered
    by 0.1 mm (normal) so that links are loaded. With ``collisions``, cubes of ``block``^3
    masses are separate atoms and contacts are on (a visco-elastic buffer of 0.8 spacing: at
    rest no contact force acts, but the grid and the candidate checks run)."""
    import tcement as tc
    from tcement.lattice import cubic_lattice

    nx, ny, nz = (int(v) for v in shape)
    pos, pairs = cubic_lattice(nx, ny, nz, spacing=SPACING)
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    atom = None
    if collisions:
        g = np.stack(np.meshgrid(np.arange(nx) // block, np.arange(ny) // block, np.arange(nz) // block,
                                 indexing="ij"), -1).reshape(-1, 3)
        by, bz = -(-ny // block), -(-nz // block)
        atom = (g[:, 0] * by + g[:, 1]) * bz + g[:, 2]
    b.add_masses(pos, MASS, atom=atom)
    b.add_links(pairs, tc.ViscoElastic(stiffness=STIFFNESS, damping=0.0))
    if collisions:
        b.enable_collisions(tc.ViscoElasticBuffer(stiffness=STIFFNESS, threshold=0.8 * SPACING, damping=0.0))
    rng = np.random.default_rng(seed)
    b.set_positions(np.arange(len(pos)), pos + rng.normal(0.0, 1e-4, pos.shape))
    return b


def lattice_case(shape, precision: str = "f32", threads: int | None = 2, collisions: bool = False,
                 seconds: float = 2.0, case: str | None = None, block: int = 5) -> dict:
    """Throughput of one lattice in this process. ``threads=None``: Taichi's default (tests)."""
    from tcement import runtime

    runtime.ensure("cpu", threads)
    rss0 = peak_rss_bytes()
    t0 = time.perf_counter()
    b = lattice_builder(shape, collisions=collisions, block=block)
    sim = b.finalize(dt=DT, precision=precision, threads=threads)
    build_s = time.perf_counter() - t0
    # At rest the lattice never needs single steps: compile only the fused kernel in use.
    m = measure(sim, seconds, all_variants=False)
    n, nl = sim.mass_count, sim.link_count
    peak = peak_rss_bytes() - rss0
    row = {"case": case or "lattice_{}x{}x{}".format(*shape), "shape": list(map(int, shape)),
           "collisions": bool(collisions), "masses": int(n), "links": int(nl), "precision": precision,
           "threads": threads or os.cpu_count(), "threads_setting": threads, "dt": DT, **m, "build_s": build_s,
           "peak_rss_delta_bytes": int(peak), "bytes_per_mass": peak / n,
           "rss_after_bytes": current_rss_bytes(), "execution": sim.execution["mode"],
           "execution_reason": sim.execution["reason"], **sim.stats()}
    sim.close()
    return _rates(row)


# --------------------------------------------------------------------------- scenes
def build_pile(collisions: bool, precision: str = "f32", cement: bool = False):
    """30 triple hexagonal atoms side by side in 3 layers on the ground + a pendulum: 1,563 masses
    (the hexa wall's count). Contacts between atoms with ``collisions``; ground always; with
    ``cement``, the instantaneous cement set between touching atoms (the hexa wall stand-in:
    cement, collisions, ground, pendulum all on)."""
    import tcement as tc

    atom = tc.atoms.hex_triple()
    ext = atom.positions.max(0) - atom.positions.min(0)
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=0.01)
    mesh = atom.mesh
    for k in range(30):
        i, j, l = k % 5, (k // 5) % 2, k // 10
        b.add_atom(atom, position=(i * (ext[0] + mesh), j * (ext[1] + mesh), 0.005 + l * (ext[2] + mesh)))
    if cement:
        b.cement(tc.Cement(stiffness=2000.0, damping=0.5), contact_distance=1.05 * mesh)
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0)
    if collisions:
        b.enable_collisions(tc.ViscoElasticBuffer(stiffness=1e4, threshold=0.01, damping=1.0))
    b.add_pendulum(pivot=(0.0, -0.3, 0.5), bob_mass=5.0, length=0.45, angle=0.5, plane="yz", bob_radius=0.02)
    return b


STANDINS = {
    # name: (collisions, cement)
    "pile_1563_contacts": (True, False),
    "pile_1563_nocontacts": (False, False),
    "hexwall_standin_1563": (True, True),
}


def scene_case(source: str, threads: int | None = None, seconds: float = 3.0, precision: str | None = None,
               overrides=(), arch: str = "cpu") -> dict:
    """Steps/s and real-time factor of one scene at its configured step. ``source``: a YAML
    config path (built with ``tcement.scenes.build_scene``, construction stage included but
    not timed) or a stand-in name of :data:`STANDINS` (stepped at 0.9x its stability bound)."""
    from tcement import runtime

    cfg = None
    if source not in STANDINS:
        from tcement.config import load_config
        from tcement.scenes import build_scene

        ov = list(overrides)
        if precision:
            ov.append(f"simulation.precision={precision}")
        cfg = load_config(source, overrides=ov)
        if threads is None:
            threads = cfg.simulation.threads
    runtime.ensure(arch, threads)
    rss0 = peak_rss_bytes()
    t0 = time.perf_counter()
    if cfg is None:
        coll, cem = STANDINS[source]
        prec = precision or "f32"
        b = build_pile(coll, prec, cement=cem)
        dt = 0.9 * b.max_stable_dt()
        sim = b.finalize(dt=dt, precision=prec, threads=threads, arch=arch)
        name, kind, cfg_path = source, "stand-in", None
        settle = 0.0
    else:
        sim = build_scene(cfg, arch=arch, threads=threads)
        dt = sim.dt
        name, kind, cfg_path = cfg.name, "config", str(source)
        prec = cfg.simulation.precision
        settle = float(cfg.simulation.settle_time)
    build_s = time.perf_counter() - t0
    m = measure(sim, seconds)
    n, nl = sim.mass_count, sim.link_count
    peak = peak_rss_bytes() - rss0
    tab = sim.model.links
    applied = list(ov) if cfg is not None else []
    from tcement import links as L

    row = {"case": f"scene:{name}", "scene": name, "kind": kind, "config": cfg_path, "masses": int(n),
           "links": int(nl), "cement_links": int(np.count_nonzero(tab.type == L.CEMENT)),
           "precision": prec, "threads": threads or os.cpu_count(), "threads_setting": threads, "dt": float(dt),
           "stability_dt": float(sim.max_stable_dt()), "arch": arch,
           "settle_time": settle, "overrides": applied, **m, "build_s": build_s,
           "realtime_factor": m["steps_per_s"] * dt,
           "collisions": sim.builder.collisions is not None, "ground": sim.builder.ground is not None,
           "peak_rss_delta_bytes": int(peak), "bytes_per_mass": peak / n, "broken_links": sim.broken_links(),
           "execution": sim.execution["mode"], "execution_reason": sim.execution["reason"], **sim.stats()}
    return _rates(row)


# --------------------------------------------------------------------------- work-precision scenes
def _elastic_builder():
    """Smooth test scene: a free column of 4 parallelepiped atoms (45 masses each, 2x2x4 cm)
    cemented face to face, undamped, no gravity, no ground, no contacts; a smooth initial
    velocity field (bending + stretching, zero net momentum) keeps every link in its linear
    range (cement below its peak: no break)."""
    import tcement as tc

    atom = tc.atoms.parallelepiped(damping=0.0)
    ext = atom.positions.max(0) - atom.positions.min(0)
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    for k in range(4):
        b.add_atom(atom, position=(0.0, 0.0, k * (ext[2] + atom.mesh)))
    b.cement(tc.Cement(stiffness=2000.0, damping=0.0), contact_distance=1.05 * atom.mesh)
    x = b.positions()
    z = (x[:, 2] - x[:, 2].min()) / np.ptp(x[:, 2])
    v = np.stack([0.04 * np.sin(np.pi * z), 0.02 * np.cos(np.pi * z), 0.02 * np.cos(np.pi * z)], 1)
    v -= v.mean(0)
    return b, float(ext.max()), v


def _fracture_builder():
    """Fracture test scene: a wall of 4 x 3 cemented cubes standing on the ground (gravity,
    ground, contacts on), hit in the middle by a free cube thrown at 4 m/s from 3 cm away."""
    import tcement as tc

    atom = tc.atoms.cube()
    mesh = atom.mesh
    r = 0.5 * 0.8 * mesh  # contact radius
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=0.001)
    pitch = 2 * mesh
    for j in range(4):
        for l in range(3):
            b.add_atom(atom, position=(0.0, j * pitch, r + l * pitch))
    b.cement(tc.Cement(stiffness=2000.0, damping=0.1), contact_distance=1.05 * mesh)
    b.add_atom(atom, position=(-mesh - 0.03, 1.5 * pitch, r + 1.0 * pitch), velocity=(4.0, 0.0, 0.0))
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0)
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=5000.0, threshold=0.8 * mesh, damping=0.2))
    return b, float(mesh), None


WP_SCENES = {"elastic": (_elastic_builder, 0.5), "fracture": (_fracture_builder, 0.04)}  # (builder, duration s)


def _cement_strain(sim, x) -> float:
    """Largest relative stretch (d - d0) / d0 of the intact cement links at positions ``x``."""
    t = sim.model.links
    c = sim.cement_mask() & (sim.link_states() == 0)
    if not np.any(c):
        return 0.0
    p = t.pairs[c]
    d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
    return float(np.max((d - t.rest[c]) / t.rest[c]))


def _trajectory(build, dt, precision, threads, n_samples, sample_steps, warm: bool = True,
                substeps: int = 9) -> dict:
    """Run one (dt, precision) of a work-precision scene: positions and energy at every sample,
    the wall time of the stepping alone (compiled beforehand), broken links and fragments."""
    b, size, v_init = build()
    sim = b.finalize(dt=dt, precision=precision, threads=threads, steps_per_launch=substeps)
    if v_init is not None:
        sim.set_velocities(v_init)
    v0 = sim.velocities()
    # The initial state as the Simulation holds it (X(n-1) from the velocities).
    x0s, xp0s = sim.positions(), sim.previous_positions()
    compile_s = 0.0
    if warm:
        # Compile at rest (no impact, no break during the warm-up), then restore the initial state.
        sim.set_velocities(np.zeros_like(v0))
        compile_s = warm_up(sim, has_contacts(sim))
        warm_broke = sim.broken_links()
        sim.set_positions(x0s, previous=xp0s)
        if warm_broke:
            raise RuntimeError("a cement link broke during the compile warm-up; the warm-up must be shorter")
    xs = [sim.positions()]
    es = [sim.energy()["total"]]
    broken = [0]
    wall = 0.0
    strain = _cement_strain(sim, xs[0])
    for _ in range(n_samples):
        t0 = time.perf_counter()
        sim.step(sample_steps)
        wall += time.perf_counter() - t0
        x = sim.positions()
        xs.append(x)
        es.append(sim.energy()["total"])
        broken.append(sim.broken_links())
        strain = max(strain, _cement_strain(sim, x))
    steps = n_samples * sample_steps
    out = {"x": np.array(xs), "e": np.array(es), "broken": np.array(broken), "wall_s": wall,
           "compile_s": compile_s, "steps": steps, "masses": sim.mass_count, "links": sim.link_count,
           "fragments": len(sim.fragments()), "broken_links": sim.broken_links(), "size": size,
           "ke0": 0.5 * float(np.sum(sim.model.np["mass"][:, None] * v0 ** 2)), "max_cement_strain": strain,
           "stability_dt": sim.max_stable_dt(), **sim.stats()}
    sim.close()
    return out


def work_precision(scene: str = "elastic", n_dt: int = 5, precisions=("f32", "f64"), threads: int | None = 2,
                   duration: float | None = None, n_samples: int = 50, ref_factor: int = 4,
                   dt_top: float | None = None, substeps: int = 9) -> dict:
    """Speed against error for ``scene`` ("elastic" or "fracture"). Step sizes: ``dt_top`` (default
    the stability bound) / 2^k, k < ``n_dt``; reference: f64 at (smallest step) / ``ref_factor``.
    Every run is sampled ``n_samples`` times at the same simulated instants (multiples of the
    largest step, each sample interval a multiple of 9, hence of the fused step count for
    ``substeps`` 3 or 9, so no single-step launch is timed unless contacts ask for one).
    Returns {"rows": [...], "order": {precision: [...]}, ...}.

    Errors (the ``error`` object of each row), against the reference at the same instants:
    ``position`` max |x - x_ref| over masses and samples, as a fraction of the atom size;
    ``position_rms`` the rms over masses, max over samples, same unit; for the fracture scene
    ``position`` is taken over the elastic phase only (samples before the reference's first
    break) and ``position_all`` over the whole run; ``energy`` max |E - E_ref| / E_kin(0);
    ``energy_drift`` max |E - E(0)| / E_kin(0) (the run's own); ``broken_links``,
    ``fragments`` and their reference values ``*_ref`` at the end.
    """
    from tcement import runtime

    build, default_duration = WP_SCENES[scene]
    runtime.ensure("cpu", threads)
    b, size, _ = build()
    bound = b.max_stable_dt()
    top = float(dt_top) if dt_top else bound * (1.0 - 1e-9)
    dts = [top / 2 ** k for k in range(n_dt)]
    ref_dt = dts[-1] / ref_factor
    duration = float(duration or default_duration)
    # sample interval in steps of the largest dt: a multiple of 9 (the default fused count, also
    # of 3): every dt_k interval is sample0 * 2^k steps.
    total0 = max(1, int(round(duration / top)))
    sample0 = 9 * max(1, int(round(total0 / n_samples / 9)))
    n_samples = max(1, int(round(total0 / sample0)))
    sim_time = n_samples * sample0 * top
    ref = _trajectory(build, ref_dt, "f64", threads, n_samples, sample0 * 2 ** (n_dt - 1) * ref_factor,
                      substeps=substeps)
    first_break = np.nonzero(ref["broken"] > 0)[0]
    elastic_until = int(first_break[0]) if first_break.size else len(ref["broken"])  # samples [0, this)
    rows = []
    base = {"section": "precision", "case": f"wp_{scene}", "scene": scene, "masses": ref["masses"],
            "substeps": substeps, "links": ref["links"], "threads": threads or os.cpu_count(),
            "threads_setting": threads, "sim_time": sim_time, "stability_dt": bound,
            "atom_size": size, "samples": n_samples}
    rows.append({**base, "role": "reference", "precision": "f64", "dt": ref_dt, "dt_over_bound": ref_dt / bound,
                 "steps": ref["steps"], "wall_s": ref["wall_s"], "wall_per_sim_s": ref["wall_s"] / sim_time,
                 "steps_per_s": ref["steps"] / ref["wall_s"], "broken_links": ref["broken_links"],
                 "fragments": ref["fragments"], "max_cement_strain": ref["max_cement_strain"],
                 "elastic_samples": elastic_until, "error": None})
    scale_e = ref["ke0"] if ref["ke0"] > 0 else 1.0
    for prec in precisions:
        for k, dt in enumerate(dts):
            r = _trajectory(build, dt, prec, threads, n_samples, sample0 * 2 ** k, substeps=substeps)
            dx = np.linalg.norm(r["x"] - ref["x"], axis=2)  # (samples+1, masses)
            el = dx[:max(elastic_until, 1)]
            err = {"position": float(el.max() / size),
                   "position_rms": float(np.sqrt((el ** 2).mean(1)).max() / size),
                   "position_all": float(dx.max() / size),
                   "energy": float(np.max(np.abs(r["e"] - ref["e"])) / scale_e),
                   "energy_drift": float(np.max(np.abs(r["e"] - r["e"][0])) / scale_e),
                   "broken_links": r["broken_links"], "broken_links_ref": ref["broken_links"],
                   "fragments": r["fragments"], "fragments_ref": ref["fragments"]}
            row = {**base, "role": "measure", "precision": prec, "dt": dt, "dt_over_bound": dt / bound,
                   "steps": r["steps"], "wall_s": r["wall_s"], "compile_s": r["compile_s"],
                   "wall_per_sim_s": r["wall_s"] / sim_time, "steps_per_s": r["steps"] / r["wall_s"],
                   "broken_links": r["broken_links"], "fragments": r["fragments"],
                   "grid_rebuilds": r["grid_rebuilds"], "error": err,
                   "reference": {"dt": ref_dt, "precision": "f64"}}
            rows.append(_rates(row))
    order = {}
    for prec in precisions:
        e = [r["error"]["position"] for r in rows if r["role"] == "measure" and r["precision"] == prec]
        order[prec] = [float(math.log2(a / c)) if a > 0 and c > 0 else None for a, c in zip(e, e[1:])]
    for r in rows:
        if r["role"] == "reference":
            _rates(r)
    return {"rows": rows, "order": order, "scene": scene, "dts": dts, "ref_dt": ref_dt,
            "elastic_samples": elastic_until, "samples": n_samples}
