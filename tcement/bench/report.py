"""report.md and plots of ``tcement bench`` from the data of ``bench.json`` (matplotlib Agg).

Targets of issue 8 are listed next to the measured values; a target is evaluated from what the
file holds (``n/a`` when the section or size was not run).
"""

from __future__ import annotations

import math
import os
import re

TARGETS_LINK = [  # (label, case, precision, M link-steps/s)
    ("f32, small lattice 10x10x16", "core_small", "f32", 100e6),
    ("f32, large lattice 40x40x40", "core_large", "f32", 210e6),
    ("f64, small lattice 10x10x16", "core_small", "f64", 90e6),
    ("f64, large lattice 40x40x40", "core_large", "f64", 190e6),
]
HEXWALL_STEPS = 5000.0
SCALING_RATIO = 2.0
LAMMPS = {"core_small": "80 M (1 thread)", "core_large": "160 M (2 threads)"}


def _ok(rows):
    return [r for r in rows if not r.get("failed")]


def _sec(data, name):
    return [r for r in data.get("rows", []) if r.get("section") == name]


def _f(v, fmt="{:.3g}"):
    if v is None:
        return "n/a"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return fmt.format(v)


def _M(v):
    return "n/a" if v is None else f"{v / 1e6:.1f} M"


def _table(head, rows) -> list:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


def series_key(r):
    return (r["precision"], r["threads"], bool(r.get("collisions")))


def scaling_ratios(rows) -> dict:
    """(precision, threads, collisions) -> (max/min ns per mass-step, smallest and largest masses)."""
    out = {}
    groups = {}
    for r in _ok(rows):
        groups.setdefault(series_key(r), []).append(r)
    for k, g in groups.items():
        v = [r["ns_per_mass_step"] for r in g if r.get("ns_per_mass_step")]
        if len(v) >= 2:
            out[k] = (max(v) / min(v), min(r["masses"] for r in g), max(r["masses"] for r in g))
    return out


def marginal_memory(rows) -> dict:
    """(precision, threads, collisions) -> bytes per extra mass between the two largest sizes
    (the fixed cost of the runtime and the compiler cancels out)."""
    out = {}
    groups = {}
    for r in _ok(rows):
        groups.setdefault(series_key(r), []).append(r)
    for k, g in groups.items():
        g = sorted(g, key=lambda r: r["masses"])
        if len(g) >= 2 and g[-1]["masses"] > g[-2]["masses"]:
            out[k] = ((g[-1]["peak_rss_delta_bytes"] - g[-2]["peak_rss_delta_bytes"])
                      / (g[-1]["masses"] - g[-2]["masses"]), g[-2]["masses"], g[-1]["masses"])
    return out


def hexwall_row(scene_rows):
    """The hexa wall scene from the configs if there is one, else the built-in stand-in."""
    ok = _ok(scene_rows)
    for r in ok:
        if r.get("kind") == "config" and re.search(r"hex.*wall|wall.*hex", str(r.get("scene", "")), re.I):
            return r
    for r in ok:
        if r.get("scene") == "hexwall_standin_1563":
            return r
    return None


def targets(data) -> list:
    """Rows (target, measured, status) of the issue's performance targets."""
    out = []
    core = _ok(_sec(data, "core"))
    for label, case, prec, tgt in TARGETS_LINK:
        rs = [r for r in core if r["case"] == case and r["precision"] == prec]
        if not rs:
            out.append((f"{label}: >= {tgt / 1e6:.0f} M link-steps/s", "n/a (not run)", "n/a"))
            continue
        best = max(rs, key=lambda r: r["link_steps_per_s"])
        meas = ", ".join(f"{r['threads']} thr {_M(r['link_steps_per_s'])}"
                         for r in sorted(rs, key=lambda r: r["threads"]))
        out.append((f"{label}: >= {tgt / 1e6:.0f} M link-steps/s (LAMMPS {LAMMPS[case]})", meas,
                    "PASS" if best["link_steps_per_s"] >= tgt else "FAIL"))
    hw = hexwall_row(_sec(data, "scenes"))
    if hw is None:
        out.append(("hexa wall, everything on: >= 5000 steps/s and faster than real time", "n/a (not run)", "n/a"))
    else:
        src = ("config " + str(hw["scene"]) if hw.get("kind") == "config"
               else "stand-in (30 hex_triple, cement, contacts, ground, pendulum)")
        ok = hw["steps_per_s"] >= HEXWALL_STEPS and hw["realtime_factor"] >= 1.0
        out.append(("hexa wall, everything on: >= 5000 steps/s and faster than real time",
                    f"{hw['steps_per_s']:.0f} steps/s, real-time x{hw['realtime_factor']:.2f} at dt={hw['dt']:.3g} s, "
                    f"{hw['precision']} {hw['threads']} thr ({src})", "PASS" if ok else "FAIL"))
    rat = scaling_ratios(_sec(data, "scaling"))
    if not rat:
        out.append(("cost per mass-step within 2x from 1e3 to 1e6 masses", "n/a (not run)", "n/a"))
    else:
        worst = max(rat.items(), key=lambda kv: kv[1][0])
        full = all(lo <= 1000 and hi >= 1_000_000 for _, lo, hi in rat.values())
        (prec, th, coll), (ratio, lo, hi) = worst
        meas = (f"worst series {prec} {th} thr contacts {'on' if coll else 'off'}: x{ratio:.2f} "
                f"({lo:,}..{hi:,} masses); all series: "
                + ", ".join(f"{p}/{t}/{'on' if c else 'off'} x{v[0]:.2f}" for (p, t, c), v in sorted(rat.items())))
        status = ("PASS" if ratio <= SCALING_RATIO else "FAIL") + ("" if full else " (partial range)")
        out.append(("cost per mass-step within 2x from 1e3 to 1e6 masses", meas, status))
    return out


# --------------------------------------------------------------------------- plots
def write_plots(data, out) -> list:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    written = []
    sc = _ok(_sec(data, "scaling"))
    if sc:
        fig = Figure(figsize=(7, 5), layout="constrained")
        ax = fig.subplots()
        groups = {}
        for r in sc:
            groups.setdefault(series_key(r), []).append(r)
        for (prec, th, coll), g in sorted(groups.items()):
            g = sorted(g, key=lambda r: r["masses"])
            ax.plot([r["masses"] for r in g], [r["ns_per_mass_step"] for r in g],
                    marker="o" if prec == "f32" else "s", linestyle="-" if coll else "--",
                    label=f"{prec}, {th} thr, contacts {'on' if coll else 'off'}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("masses")
        ax.set_ylabel("wall time per mass-step (ns)")
        ax.set_title("Scaling: cubic lattice, axis + body-diagonal links")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        p = os.path.join(out, "scaling.png")
        fig.savefig(p, dpi=110, bbox_inches="tight")
        written.append(p)
    wp = [r for r in _ok(_sec(data, "precision")) if r.get("role") != "hard"]
    scenes = sorted({r["scene"] for r in wp})
    if scenes:
        fig = Figure(figsize=(6 * len(scenes), 8), layout="constrained")
        axes = fig.subplots(2, len(scenes), squeeze=False)
        for j, scene in enumerate(scenes):
            rs = [r for r in wp if r["scene"] == scene and r.get("role") == "measure"]
            for prec in sorted({r["precision"] for r in rs}):
                g = sorted([r for r in rs if r["precision"] == prec], key=lambda r: -r["dt"])
                x = [r["wall_per_sim_s"] for r in g]
                for i, key in enumerate(("position", "energy")):
                    y = [max(r["error"][key], 1e-16) for r in g]
                    ax = axes[i][j]
                    ax.plot(x, y, marker="o" if prec == "f32" else "s", label=prec,
                            color={"f32": "tab:blue", "f64": "tab:orange"}.get(prec))
                    for xx, yy, r in zip(x, y, g):
                        ax.annotate(f"{r['dt_over_bound']:.3g}", (xx, yy), fontsize=6, xytext=(3, 3),
                                    textcoords="offset points")
            for i, lab in enumerate(("position error / atom size" + (" (elastic phase)" if scene == "fracture" else ""),
                                     "energy error / initial kinetic energy")):
                ax = axes[i][j]
                ax.set_xscale("log")
                ax.set_yscale("log")
                ax.set_xlabel("wall seconds per simulated second")
                ax.set_ylabel(lab)
                ax.set_title(f"work-precision: {scene} (labels: dt / stability bound)", fontsize=9)
                ax.grid(True, which="both", alpha=0.3)
                ax.legend(fontsize=8)
        p = os.path.join(out, "work_precision.png")
        fig.savefig(p, dpi=110, bbox_inches="tight")
        written.append(p)
    core = _ok(_sec(data, "core"))
    if core:
        fig = Figure(figsize=(7, 4), layout="constrained")
        ax = fig.subplots()
        labels, vals = [], []
        for r in sorted(core, key=lambda r: (r["case"], r["precision"], r["threads"])):
            labels.append(f"{r['case'][5:]}\n{r['precision']} {r['threads']}t")
            vals.append(r["link_steps_per_s"] / 1e6)
        ax.bar(range(len(vals)), vals, color="tab:blue")
        for label, case, prec, tgt in TARGETS_LINK:
            idx = [i for i, r in enumerate(sorted(core, key=lambda r: (r["case"], r["precision"], r["threads"])))
                   if r["case"] == case and r["precision"] == prec]
            if idx:
                ax.hlines(tgt / 1e6, min(idx) - 0.4, max(idx) + 0.4, colors="tab:red")
        ax.set_xticks(range(len(vals)))
        ax.set_xticklabels(labels, fontsize=7)
        ax.set_ylabel("M link-steps/s")
        ax.set_title("Reference lattices (red: targets)")
        p = os.path.join(out, "core.png")
        fig.savefig(p, dpi=110, bbox_inches="tight")
        written.append(p)
    return written


# --------------------------------------------------------------------------- report
def _peers_links_vulkan(data) -> list:
    """Report sections of ``bench peers``, ``bench links`` and ``bench vulkan``."""
    L = []
    secs = data.get("sections", {})
    summ = data.get("summary", {})
    if "peers" in secs:
        L += ["## vs LAMMPS", "",
              "The reference lattice as LAMMPS harmonic bonds (`fix nve`, OPENMP package) in the same run, the two "
              "sides alternated; each side's best of 1 and 2 threads and of its repeats.", ""]
        for n in secs["peers"].get("notes", []):
            L += [f"Note: {n}", ""]
        rat = summ.get("peers") or {}
        if rat:
            L += _table(["lattice", "masses", "precision", "tcement link-steps/s", "tcement threads",
                         "LAMMPS link-steps/s", "LAMMPS threads", "vs LAMMPS"],
                        [[k.split("_")[0], f"{v['masses']:,}", k.split("_")[1], _M(v["tcement"]),
                          f"{v['tcement_threads']} ({v.get('tcement_execution')})", _M(v["lammps"]),
                          v["lammps_threads"], f"{v['ratio']:.2f}x"] for k, v in sorted(rat.items())])
    lk = summ.get("links") or {}
    if "links" in secs:
        L += ["## Damped links", "",
              "Cost per link-step of the 15,603-mass hexa wall (damped atom and cement links, contacts and ground, "
              "before the impact) against the bare undamped 64,000-mass lattice; best execution of each.", ""]
        rows = _ok(_sec(data, "links"))
        L += _table(["case", "masses", "links", "threads", "execution", "steps/s", "ns/link-step"],
                    [[r["case"], f"{r['masses']:,}", f"{r['links']:,}", r.get("threads_setting") or "auto",
                      r.get("execution"), f"{r['steps_per_s']:.0f}", f"{1e9 / r['link_steps_per_s']:.2f}"]
                     for r in rows])
        if lk:
            L += [f"Damped wall / bare lattice: x{lk['ratio']:.2f} per link-step (target <= 2).", ""]
    if "vulkan" in secs:
        L += ["## Vulkan", ""]
        for n in secs["vulkan"].get("notes", []):
            L += [f"Note: {n}", ""]
        L += _table(["case", "masses", "steps/s", "broken links", "device"],
                    [[r["case"], f"{r['masses']:,}", f"{r['steps_per_s']:.0f}", r.get("broken_links"),
                      r.get("device", "")] for r in _ok(_sec(data, "vulkan"))])
    return L


def _runs(data) -> list:
    """Report section of ``bench runs``: each scene's best command against its stepping, with the
    split of summary.json's timings, and the warm worker's cells."""
    best = (data.get("summary") or {}).get("runs") or {}
    if not best:
        return []
    L = ["## Whole runs", "",
         "`tcement run configs/<scene>.yaml --no-video` in a fresh process, best of the repeats: the command's "
         "wall clock against `sim_wall_s` (stepping with the per-frame measures); fixed = command - sim_wall "
         "(target: at most sim_wall); the real-time factor is steps/s x dt (target 2.0 for the columns, 1.0 for "
         "the walls). Split (s) from summary.json.", ""]
    keys = ("startup", "scene", "compile", "settle", "stepping", "measures", "outputs", "plots")
    rows = []
    for name, v in best.items():
        t = v.get("timings") or {}
        ok = v["fixed_s"] <= v["sim_wall_s"] and v["realtime_factor"] >= (v.get("target_realtime") or 0.0)
        rows.append([name, f"{v['command_wall_s']:.2f}", f"{v['sim_wall_s']:.2f}", f"{v['fixed_s']:.2f}",
                     f"{v['realtime_factor']:.2f}"] + [_f(t.get(f"{k}_s"), "{:.2f}") for k in keys]
                    + ["PASS" if ok else "FAIL"])
    L += _table(["scene", "command s", "sim_wall s", "fixed s", "real-time", *keys, "targets"], rows)
    cells = [r for r in _ok(_sec(data, "runs")) if r.get("case") == "warm_cell"]
    if cells:
        L += ["Warm worker: the medium column's sweep cells one after another in one process (each with its "
              "still); the first pays the process's compiles. Target: a warm cell at most 1 s over its stepping.", ""]
        L += _table(["cell", "peak_ratio", "status", "cell wall s", "stepping s", "over stepping s"],
                    [[r["cell"], r["value"], r["status"], f"{r['cell_wall_s']:.2f}", _f(r.get("stepping_s"), "{:.2f}"),
                      _f(r.get("overhead_s"), "{:.2f}")] for r in cells])
    return L


def write_report(data, out, plots=()) -> str:
    m = data.get("machine", {})
    L = ["# tcement benchmark", ""]
    git = m.get("git") or {}
    L += [f"Measured {m.get('date')} on {m.get('cpu')} ({m.get('cores')} cores, {m.get('cores_available')} available, "
          f"{_f((m.get('memory_bytes') or 0) / 2**30, '{:.0f}')} GiB), {m.get('system')}, python {m.get('python')}, "
          f"taichi {m.get('taichi')} (CPU backend), numpy {m.get('numpy')}, tcement {m.get('tcement')} "
          f"(git {str(git.get('commit'))[:10]}{' + local changes' if git.get('dirty') else ''}). "
          f"Load average at start {m.get('loadavg_start')}, at end {m.get('loadavg_end')} "
          "(other jobs on the machine lower every number).", ""]
    secs = data.get("sections", {})
    if secs:
        L += ["Sections: " + "; ".join(f"{k} {v.get('date')}{' (--quick)' if v.get('quick') else ''}"
                                       for k, v in sorted(secs.items())) + ".", ""]
        if any(v.get("quick") for v in secs.values()):
            L += ["**Quick run** (`--quick`): small sizes and short times; not the numbers to quote.", ""]
    L += ["Rates count each link once per step (a link-step); steps/s is time steps of the whole scene per "
          "wall second. Each case runs in its own process; compile time is excluded (reported separately).", ""]

    L += ["## Targets (issue 8)", ""]
    L += _table(["target", "measured", "status"], targets(data))

    core = _sec(data, "core")
    if core:
        L += ["## Reference lattices", "",
              "Cubic lattice, spacing 1 cm, 10 g masses, k = 1000 N/m, undamped, no gravity, T = 1e-4 s, axis + "
              "body-diagonal links, positions jittered by 0.1 mm.", ""]
        L += _table(["case", "masses", "links", "precision", "threads", "steps/s", "mass-steps/s", "link-steps/s",
                     "ns/mass-step", "peak MiB", "compile s"],
                    [[r["case"], f"{r['masses']:,}", f"{r['links']:,}", r["precision"], r["threads"],
                      _f(r["steps_per_s"], "{:.0f}"), _M(r["mass_steps_per_s"]), _M(r["link_steps_per_s"]),
                      _f(r["ns_per_mass_step"], "{:.2f}"), _f(r["peak_rss_delta_bytes"] / 2**20, "{:.0f}"),
                      _f(r["compile_s"], "{:.2f}")] if not r.get("failed") else
                     [r["case"], "", "", r.get("precision"), r.get("threads"), "FAILED: " + r["failed"][:80], "", "", "",
                      "", ""] for r in sorted(core, key=lambda r: (r["case"], r.get("precision") or "", r.get("threads") or 0))])

    sc = _sec(data, "scaling")
    if sc:
        L += ["## Scaling", "",
              "The same lattice from 10^3 to 10^6 masses; contacts on: the lattice cut into cubes of 5^3 masses, each "
              "a separate atom, a visco-elastic buffer of threshold 0.8 spacing (no contact force at rest; the grid, "
              "the neighbour lists and their rebuilds run). Peak memory is the rise of the process's peak RSS over "
              "the build and the run (it includes the builder's numpy arrays), per mass.", ""]
        L += _table(["masses", "links", "contacts", "precision", "threads", "steps/s", "link-steps/s", "ns/mass-step",
                     "bytes/mass", "grid rebuilds", "build s", "compile s"],
                    [[f"{r['masses']:,}", f"{r['links']:,}", "on" if r["collisions"] else "off", r["precision"],
                      r["threads"], _f(r["steps_per_s"], "{:.1f}"), _M(r["link_steps_per_s"]),
                      _f(r["ns_per_mass_step"], "{:.2f}"), _f(r["bytes_per_mass"], "{:.0f}"), r["grid_rebuilds"],
                      _f(r["build_s"], "{:.1f}"), _f(r["compile_s"], "{:.1f}")] if not r.get("failed") else
                     [r["case"], "", "", r.get("precision"), r.get("threads"), "FAILED: " + r["failed"][:80], "", "", "",
                      "", "", ""]
                     for r in sorted(sc, key=lambda r: (bool(r.get("collisions")), r.get("precision") or "",
                                                        r.get("threads") or 0, r.get("masses") or 0))])
        rat = scaling_ratios(sc)
        mem = marginal_memory(sc)
        if rat:
            L += ["Cost per mass-step, largest over smallest across sizes (target <= 2), and the memory per extra "
                  "mass between the two largest sizes (peak RSS; the runtime's fixed cost cancels):", ""]
            L += _table(["precision", "threads", "contacts", "ratio", "masses", "bytes per extra mass"],
                        [[p, t, "on" if c else "off", f"{v[0]:.2f}", f"{v[1]:,}..{v[2]:,}",
                          _f(mem.get((p, t, c), (None,))[0], "{:.0f}")]
                         for (p, t, c), v in sorted(rat.items())])

    wp = _sec(data, "precision")
    if wp:
        summ = data.get("summary", {}).get("precision", {})
        L += ["## Speed against error (work-precision)", "",
              "For each step size (the stability bound, then halved) and precision: the wall time to simulate one "
              "second (stepping only, compiled beforehand) and the error against a float64 run at a step 4x smaller "
              "than the smallest, sampled at the same instants. Position error: the largest distance to the "
              "reference over masses and samples, as a fraction of the atom size (for the fracture scene over the "
              "elastic phase, the samples before the reference's first break; `all` over the whole run). Energy "
              "error: the largest |E - E_ref| over the samples, over the initial kinetic energy.", "",
              "* `elastic`: a free column of 4 cemented parallelepiped atoms (180 masses), undamped, no gravity, "
              "a smooth initial velocity field, no break.",
              "* `fracture`: a wall of 4 x 3 cemented cubes on the ground (gravity, ground, contacts) hit by a cube "
              "thrown at 4 m/s from 3 cm away.", "",
              "These scenes are small (about 100-200 masses): their wall time is mostly per-launch and per-step "
              "overhead (and, in the fracture scene, the single-step launches and grid rebuilds that a fast "
              "projectile forces), not link throughput.", ""]
        hard = [r for r in _ok(wp) if r.get("role") == "hard"]
        if hard:
            L += ["### hard: f32 against f64 where position Verlet is fragile", "",
                  "The cases of `tcement.accuracy` (each its own small scene, serial, stepping timed alone): 0.1 s "
                  "falls from rest, pendulums (0.5 m rod, 5 kg bob, 60 degrees) 0.2 s after release, a 1 mm "
                  "oscillation 10 m from the origin over 2 s, a cube resting on the ground bumper (its sink "
                  "against m g / k). Error: a fraction of the reference named in the row; f64's own row shows "
                  "what is left at that step when f64 is compared with itself (0) or with the closed form.", ""]
            L += _table(["case", "detail", "precision", "dt (s)", "error", "relative to", "steps/s"],
                        [[r["case"], r["detail"], r["precision"], f"{r['dt']:.3g}", f"{r['error']:+.2e}",
                          r["reference"], f"{r['steps_per_s']:.0f}"]
                         for r in sorted(hard, key=lambda r: (r["case"], r["detail"], r["precision"], -r["dt"]))])
        for scene in sorted({r["scene"] for r in _ok(wp) if r.get("role") != "hard"}):
            rs = [r for r in _ok(wp) if r["scene"] == scene]
            ref = next((r for r in rs if r.get("role") == "reference"), None)
            if ref:
                L += [f"### {scene}: {ref['masses']} masses, {ref['links']} links, {ref['sim_time']:.4g} s simulated, "
                      f"{ref['threads']} threads; stability bound {ref['stability_dt']:.4g} s; reference f64 dt = "
                      f"{ref['dt']:.4g} s: {ref['broken_links']} broken links, {ref['fragments']} fragments", ""]
            L += _table(["precision", "dt (s)", "dt / bound", "wall s per sim s", "steps/s", "position err",
                         "position err (all)", "energy err", "energy drift", "broken (ref)", "fragments (ref)"],
                        [[r["precision"], f"{r['dt']:.4g}", f"{r['dt_over_bound']:.4g}", f"{r['wall_per_sim_s']:.3g}",
                          f"{r['steps_per_s']:.0f}", f"{r['error']['position']:.3e}", f"{r['error']['position_all']:.3e}",
                          f"{r['error']['energy']:.3e}", f"{r['error']['energy_drift']:.3e}",
                          f"{r['error']['broken_links']} ({r['error']['broken_links_ref']})",
                          f"{r['error']['fragments']} ({r['error']['fragments_ref']})"]
                         for r in sorted([r for r in rs if r.get("role") == "measure"],
                                         key=lambda r: (r["precision"], -r["dt"]))])
            order = (summ.get(scene) or {}).get("order") or {}
            for prec, o in sorted(order.items()):
                L += [f"Observed convergence order ({scene}, {prec}, position error, log2 of successive ratios): "
                      + ", ".join("n/a" if v is None else f"{v:.2f}" for v in o), ""]
        for r in wp:
            if r.get("failed"):
                L += [f"FAILED {r['case']}: {r['failed']}", ""]

    sn = _sec(data, "scenes")
    if sn:
        L += ["## Scenes at their configured step", "",
              "Config scenes (configs/*.yaml) are built with their construction stage (settling, cement set), not "
              "timed, then stepped at their configured dt, precision and threads. Stand-ins: 30 hex_triple atoms in "
              "3 layers (1,563 masses with ground and pendulum) at 0.9x their stability bound.", ""]
        L += _table(["scene", "kind", "masses", "links", "cement", "contacts", "precision", "threads", "dt (s)",
                     "steps/s", "link-steps/s", "real-time factor", "grid rebuilds"],
                    [[r["scene"] + (f" ({', '.join(r['overrides'])})" if r.get("overrides") else ""), r["kind"],
                      f"{r['masses']:,}", f"{r['links']:,}", r["cement_links"],
                      "on" if r["collisions"] else "off", r["precision"], r["threads"], f"{r['dt']:.3g}",
                      f"{r['steps_per_s']:.0f}", _M(r["link_steps_per_s"]), f"{r['realtime_factor']:.2f}",
                      r["grid_rebuilds"]] if not r.get("failed") else
                     [r["case"], "", "", "", "", "", "", "", "", "FAILED: " + r["failed"][:100], "", "", ""]
                     for r in sn])
        for n in (secs.get("scenes") or {}).get("notes", []):
            L += [f"Note: {n}", ""]
    L += _peers_links_vulkan(data)
    L += _runs(data)
    if plots:
        L += ["## Plots", ""] + [f"![{os.path.basename(p)}]({os.path.basename(p)})" for p in plots] + [""]
    text = "\n".join(L)
    path = os.path.join(out, "report.md")
    with open(path, "w") as fh:
        fh.write(text)
    return path
