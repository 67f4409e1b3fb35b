"""The sections of ``tcement bench``: each runs its cases in fresh subprocesses and returns the
rows of ``bench.json`` (printing one line per case). Not tests: nothing here asserts."""

from __future__ import annotations

import glob
import os
from pathlib import Path

from .cases import LATTICES, SCALING
from .runner import failed_row, mega, record, run_subprocess


# --------------------------------------------------------------------------- in-process cases (old API)
def run_core_case(size: str, precision: str, threads: int, seconds: float = 2.0) -> dict:
    """One reference-lattice measurement in this process (Taichi initialised with ``threads``)."""
    from .cases import lattice_case

    return lattice_case(LATTICES[size], precision, threads, collisions=False, seconds=seconds, case=f"core_{size}")


def run_pile_case(collisions: bool, precision: str, threads: int, seconds: float = 3.0) -> dict:
    from .cases import scene_case

    row = scene_case("pile_1563_contacts" if collisions else "pile_1563_nocontacts", threads=threads,
                     seconds=seconds, precision=precision)
    row["case"] = "pile_1563_" + ("contacts" if collisions else "nocontacts")
    return row


# --------------------------------------------------------------------------- sections
def core(seconds: float = 2.0, sizes=("small", "large"), precisions=("f32", "f64"), threads=(1, 2)):
    """Every core case in a fresh subprocess."""
    rows = []
    for size in sizes:
        for prec in precisions:
            for th in threads:  # None: execution "auto" on every core (the choice finalize makes)
                spec = {"kind": "lattice", "shape": list(LATTICES[size]), "precision": prec,
                        "threads": None if th is None else int(th), "collisions": False, "seconds": float(seconds),
                        "case": f"core_{size}" + ("_auto" if th is None else "")}
                res = record("core", spec, rows)
                if res is None:
                    continue
                label = "auto" if th is None else f"{th} thr"
                print(f"{res['case']:11s} {res['masses']:7d} masses {res['links']:7d} links {prec} "
                      f"{label} ({res.get('execution')}): {res['steps_per_s']:10.0f} steps/s "
                      f"{mega(res['link_steps_per_s'])} link-steps/s {mega(res['mass_steps_per_s'])} mass-steps/s",
                      flush=True)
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
                    res = record("scaling", spec, rows)
                    if res is None:
                        continue
                    print(f"{res['case']:24s} {res['masses']:8d} masses {prec} {th} thr: "
                          f"{res['steps_per_s']:9.1f} steps/s {mega(res['link_steps_per_s'])} link-steps/s "
                          f"{res['ns_per_mass_step']:6.2f} ns/mass-step {res['bytes_per_mass']:7.0f} B/mass "
                          f"rebuilds {res['grid_rebuilds']}", flush=True)
    return rows


#: Time steps of the precision section's hard cases (s): the paper scenes' T, T/2 and T/4.
HARD_STEPS = (1e-4, 5e-5, 2.5e-5)


def precision(scenes=("hard", "elastic", "fracture"), n_dt=5, precisions=("f32", "f64"), threads: int = 2,
              durations=None, fracture_precisions=None):
    """Work-precision suites (one subprocess per scene). ``n_dt``: step sizes per scene (an int,
    or a dict scene -> int). Returns (rows, summary)."""
    rows, summary = [], {}
    for scene in scenes:
        if scene == "hard":
            spec = {"kind": "hard", "precisions": list(precisions), "steps": list(HARD_STEPS)}
            res = run_subprocess(spec)
            if "failed" in res:
                rows.append(failed_row("precision", spec, res))
                continue
            for r in res["rows"]:
                r.update(section="precision", scene="hard", role="hard")
            rows.extend(res["rows"])
            print_hard(res["rows"])
            continue
        precs = list(fracture_precisions) if (scene == "fracture" and fracture_precisions) else list(precisions)
        nd = n_dt.get(scene, 4) if isinstance(n_dt, dict) else n_dt
        spec = {"kind": "wp", "scene": scene, "n_dt": int(nd), "precisions": precs, "threads": threads,
                "duration": (durations or {}).get(scene)}
        res = run_subprocess(spec)
        if "failed" in res:
            rows.append(failed_row("precision", spec, res))
            continue
        for r in res["rows"]:
            r["section"] = "precision"
        rows.extend(res["rows"])
        summary[scene] = {"order": res["order"], "dts": res["dts"], "ref_dt": res["ref_dt"],
                          "elastic_samples": res["elastic_samples"], "samples": res["samples"]}
        print_wp(res["rows"], res["order"], scene)
    return rows, summary


def print_hard(rows) -> None:
    print("precision 'hard': f32 against f64 on the integrator's hard cases (tcement.accuracy), error as a "
          "fraction of the reference named on each line", flush=True)
    for r in rows:
        print(f"  {r['case']:10s} {r['detail']:18s} {r['precision']} dt={r['dt']:.3g} s: error {r['error']:+.3e} "
              f"({r['reference']}), {r['steps_per_s']:.0f} steps/s", flush=True)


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
    for root in (Path.cwd(), Path(__file__).resolve().parents[2]):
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
            from ..config import load_config  # noqa: F401
            from ..scenes import build_scene  # noqa: F401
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
        res = record("scenes", spec, rows, res)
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
        r = record("links", spec, rows)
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
    from ..render.vulkan import rendering_available

    ok, why = rendering_available()
    if not ok:
        print(f"  vulkan skipped: {why}", flush=True)
        return [], [f"skipped: {why}"]
    rows = []
    cfg = os.path.join("configs", "column_breaks_in_three.yaml")
    r = record("vulkan", {"kind": "scene", "source": cfg, "seconds": float(seconds), "arch": "vulkan",
                         "case": "vulkan_column_breaks_in_three"}, rows)
    if r is not None:
        r["device"] = "lavapipe (CPU Vulkan): correctness path, not a speed figure"
        print(f"  {r['case']}: {r['steps_per_s']:.0f} steps/s on lavapipe (not a speed figure)", flush=True)
    return rows, ["arch vulkan on lavapipe: a check of the GPU code path, not a speed figure"]

