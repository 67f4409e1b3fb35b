"""Deliberate bugs, and the test that must catch each (``make mutants``; not run by CI).

Each mutant replaces one exact piece of text in one file of the package by a wrong one. The
runner copies the working tree (tracked files and untracked ones git does not ignore, so
uncommitted changes count) to a scratch folder, checks that each selected test passes there as it
is (the baseline), then applies the mutants one at a time and runs the test: a failing test
caught the bug, a passing one missed it. The scratch folder is removed at the end (``--keep``
keeps it). A mutant whose text no longer occurs exactly once is reported ``stale``: the code
moved on, so update its text.

    python tests/mutants.py                 # every mutant
    python tests/mutants.py --list          # names, files and tests
    python tests/mutants.py sweep-resume-lost-folder mesh-tie-rule-flipped   # some of them

Exit code 0 when every mutant run was caught, 1 otherwise (missed, stale, error, timeout).
Add a mutant for every behaviour a new test is meant to guard, and watch it caught.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    name: str
    file: str  # relative to the repository root
    old: str  # exact text, found exactly once in the file
    new: str
    test: str  # test file (relative to the root) that must catch it
    select: str | None = None  # pytest -k expression within that file (keeps the run short)
    why: str = ""


MUTANTS = [
    # ------------------------------------------------ the seven of issue 27 (no test caught them)
    Mutant("sweep-resume-lost-folder", "tcement/sweep/engine.py",
           'if r.get("hash") == c.hash and (r.get("status") != "ok" or (out / "cells" / c.id).is_dir()):',
           'if r.get("hash") == c.hash:',
           "tests/test_sweep.py", "lost",
           "a cell recorded ok whose cells/<id>/ is gone counts as done and is never rebuilt"),
    Mutant("sweep-id-ignores-outputs", "tcement/sweep/spec.py",
           "h = hashlib.sha256(text.encode() + repr(sorted(out.items())).encode()).hexdigest()",
           "h = hashlib.sha256(text.encode()).hexdigest()",
           "tests/test_sweep.py", "outputs_and",
           "cell ids ignore `still` and the outputs: a rerun with other outputs resumes into old cells"),
    Mutant("trajectory-short-accepted", "tcement/run/trajectory.py",
           "pos.shape[1] != n or have < frames:", "pos.shape[1] != n:",
           "tests/test_trajectory.py", "shorter",
           "--resume grows a trajectory.h5 shorter than the checkpoint with zero frames"),
    Mutant("trajectory-short-datasets-accepted", "tcement/run/trajectory.py",
           'have = min(int(f.attrs.get("n_frames", -1)), *(g[nm].shape[0] for nm in names))',
           'have = int(f.attrs.get("n_frames", -1))',
           "tests/test_trajectory.py", "shorter",
           "frames on disk read from n_frames alone: short datasets are grown with zero frames"),
    Mutant("usd-points-fragment-off-by-one", "tcement/export/usd.py",
           "p_frag.Set(Vt.IntArray([int(v) for v in frag[cols]]), t)",
           "p_frag.Set(Vt.IntArray([int(v) + 1 for v in frag[cols]]), t)",
           "tests/test_export.py", "late",
           "--points: the fragment primvar is one off at every frame"),
    Mutant("usd-colour-highest-atom", "tcement/export/source.py",
           "PALETTE[int(self.atom_ids[sel].min()) % len(PALETTE)]",
           "PALETTE[int(self.atom_ids[sel].max()) % len(PALETTE)]",
           "tests/test_export.py", "late",
           "a fragment's displayColor comes from its highest atom id, not the lowest"),
    Mutant("usd-colour-fragment-number", "tcement/export/source.py",
           "PALETTE[int(self.atom_ids[sel].min()) % len(PALETTE)]",
           "PALETTE[int(f) % len(PALETTE)]",
           "tests/test_export.py", "late",
           "a fragment's displayColor comes from its fragment number"),
    Mutant("mesh-tie-rule-flipped", "tcement/mesh.py",
           'k = np.searchsorted(zs, zc, side="left")', 'k = np.searchsorted(zs, zc, side="right")',
           "tests/test_mesh.py", "tie_rules",
           "a crossing at a lattice point's height counts above it: the top face comes in, the bottom out"),
    Mutant("execution-cache-ignores-steps-per-launch", "tcement/execution.py",
           "any(k is not None for _, k, _ in builder.fastened), int(steps_per_launch), anchors)",
           "any(k is not None for _, k, _ in builder.fastened), anchors)",
           "tests/test_execution.py", None,
           "a choice measured for one steps_per_launch is reused for another"),
    # ------------------------------------------------ earlier ones (reconstructed; the suite catches them)
    Mutant("execution-measure-moves-state", "tcement/execution.py",
           "    t_ser = _time_per_step(ser, state, snap, fused)\n    _restore(state, snap)\n",
           "    t_ser = _time_per_step(ser, state, snap, fused)\n",
           "tests/test_execution.py", None,
           "timing the serial kernel leaves the scene advanced by the timed steps"),
    Mutant("contacts-26-neighbour-cells", "tcement/environment/contact_funcs.py",
           "for o in range(27):", "for o in range(26):",
           "tests/test_contacts.py", "grid_contacts_equal_brute_force",
           "the neighbour lists skip one of the 27 cells around a mass"),
    Mutant("contacts-through-intact-cement", "tcement/environment/contact_funcs.py",
           "ok = lstate[cl] != 0", "ok = True",
           "tests/test_contacts.py", "skip_intact_cement",
           "masses joined by intact cement also push each other as contacts"),
    Mutant("solver-cement-never-latches", "tcement/step_funcs.py",
           "lstate[l] = 1", "lstate[l] = 0",
           "tests/test_solver.py", "numpy_reference",
           "a cement link reaching zone 4 is not broken for ever (P3)"),
    Mutant("solver-cement-softening-sign", "tcement/step_funcs.py",
           "(c_dbreak[l] - d) / (", "(c_dbreak[l] + d) / (",
           "tests/test_solver.py", "numpy_reference",
           "the falling part of zone 2 has the wrong slope"),
    Mutant("trajectory-fragment-labels-shifted", "tcement/run/trajectory.py",
           "np.asarray(atoms, dtype=np.int64))] = labels\n", "np.asarray(atoms, dtype=np.int64))] = labels + 1\n",
           "tests/test_trajectory.py", "holds_the_frames",
           "frames/fragment numbers fragments from 1"),
    Mutant("trajectory-velocities-are-positions", "tcement/run/trajectory.py",
           'g["velocities"][k] = np.asarray(v, dtype=np.float32)',
           'g["velocities"][k] = np.asarray(x, dtype=np.float32)',
           "tests/test_trajectory.py", "holds_the_frames",
           "frames/velocities holds the positions"),
    Mutant("xyz-six-digits", "tcement/export/xyz.py",
           'np.char.mod("%.9g"', 'np.char.mod("%.6g"',
           "tests/test_export.py", "extended_xyz",
           "extended XYZ floats lose the float32 bits"),
    Mutant("vtk-broken-links-drawn", "tcement/export/vtk.py",
           'links = np.nonzero(vis_link & traj.intact_at(fr["step"]))[0]', "links = np.nonzero(vis_link)[0]",
           "tests/test_export.py", "vtk",
           "VTK lines include links already broken at the frame"),
    Mutant("mesh-edge-owner-flipped", "tcement/mesh.py",
           "return (dy > 0) | ((dy == 0) & (dx < 0))", "return (dy > 0) | ((dy == 0) & (dx > 0))",
           "tests/test_mesh.py", "tie_rules",
           "a horizontal edge belongs to the other of its two triangles"),
    Mutant("mesh-shell-twice-as-thick", "tcement/mesh.py",
           "keep[tuple(idx[d <= reach].T)] = True", "keep[tuple(idx[d <= 2 * reach].T)] = True",
           "tests/test_mesh.py", "shell_is_the_inside",
           "a shell keeps cells up to twice its thickness deep"),
    Mutant("sweep-rerun-runs-everything", "tcement/sweep/engine.py",
           "if c.id not in recs or (retry_failed and", "if True or (retry_failed and",
           "tests/test_sweep.py", "2x2_grid",
           "a rerun of a finished sweep runs every cell again"),
    # ------------------------------------------------ issue 26: fatigue, driven masses, shaking table
    Mutant("fatigue-exponent-off", "tcement/fatigue.py",
           "ti.pow(x, m) * ti.cast(unit, R)", "ti.pow(x, m * 1.1) * ti.cast(unit, R)",
           "tests/test_fatigue.py", "s_n_cycles",
           "the counter's S-N line has another exponent than the law's"),
    Mutant("fatigue-no-break-at-one", "tcement/fatigue.py",
           "return dmg[bc, l] >= unit", "return dmg[bc, l] > unit",
           "tests/test_fatigue.py", "s_n_cycles",
           "a link whose damage reached 1 never breaks (the damage saturates at 1)"),
    Mutant("fatigue-cause-always-overload", "tcement/simulation.py",
           '"cause": "fatigue" if tired[l] else "overload"', '"cause": "overload"',
           "tests/test_fatigue.py", "s_n_cycles",
           "break_log calls a fatigue break an overload"),
    Mutant("fatigue-under-endurance-damages", "tcement/fatigue.py",
           "        if f > e:\n            x = (f - e)", "        if f > 0.0:\n            x = (f - e)",
           "tests/test_fatigue.py", "endurance",
           "cycles at or under the endurance limit add damage"),
    Mutant("fatigue-miner-keeps-the-worst-cycle", "tcement/fatigue.py",
           "total = ti.min(total + (counts(p, m, e) - counts(v, m, e)), unit)",
           "total = ti.max(total, counts(p, m, e) - counts(v, m, e))",
           "tests/test_fatigue.py", "miner",
           "damage is the worst cycle's, not the sum over cycles (no Miner's rule)"),
    Mutant("fatigue-cycle-from-rest-always", "tcement/fatigue.py",
           "total = ti.min(total + (counts(p, m, e) - counts(v, m, e)), unit)",
           "total = ti.min(total + counts(p, m, e), unit)",
           "tests/test_fatigue.py", "wiggles",
           "a small cycle high on the load counts as a whole cycle from rest to its peak"),
    Mutant("fatigue-no-hysteresis", "tcement/fatigue.py",
           "elif f <= p - h:", "elif f < p:",
           "tests/test_fatigue.py", "wiggles",
           "every step-to-step dip counts a cycle (no hysteresis)"),
    Mutant("shaker-friction-absolute", "tcement/environment/ground.py",
           "tx = dnew[0] - gx\n                    ty = dnew[1] - gy", "tx = dnew[0]\n                    ty = dnew[1]",
           "tests/test_drive.py", "moves_the_ground",
           "friction acts on the absolute sliding, not on the sliding relative to the moving table"),
    Mutant("shaker-springs-stay", "tcement/environment/ground.py",
           "f += -ak[i] * (xi - (apos[i] + pg))", "f += -ak[i] * (xi - apos[i])",
           "tests/test_drive.py", "moves_the_ground",
           "the foundation springs' ground ends do not move with the table"),
    Mutant("shaker-plane-stays", "tcement/environment/ground.py",
           "h -= pg[2]", "h -= 0.0 * pg[2]",
           "tests/test_drive.py", "moves_the_ground",
           "the ground plane does not move up and down with the table"),
    Mutant("drive-ramp-ignored", "tcement/motion/device.py",
           "r = ti.min(s * P[k, 6], r)", "r = ti.min(s * P[k, 6] + 1.0, r)",
           "tests/test_drive.py", "follows_its_motion",
           "a driven mass's sinusoid starts at full amplitude (the device ignores the ramp)"),
    Mutant("slot-keeps-the-old-motions", "tcement/model.py",
           "        if self.motions is not None:\n            self.motions.fill(self.motion_list)\n", "",
           "tests/test_fatigue.py", "reused",
           "a model reused for the next scene keeps the closed scene's motions (its shake)"),
    Mutant("slot-keeps-the-old-motion-dt", "tcement/solver.py",
           "        self.dt = float(dt)\n        self._fill_consts()\n",
           "        self.dt = float(dt)\n        kept, self.model.motions = self.model.motions, None\n"
           "        self._fill_consts()\n        self.model.motions = kept\n",
           "tests/test_fatigue.py", "reused",
           "a solver reused for the next scene evaluates the motions at the closed scene's time step"),
    Mutant("slot-shape-ignores-the-motion-table", "tcement/model.py",
           "    return MotionTable.shape_of(motions)\n", "    return len(motions)\n",
           "tests/test_fatigue.py", "reused",
           "a scene shaken by a table of samples takes the slot of one shaken by a sinusoid"),
    Mutant("snapshot-without-the-counter", "tcement/device_io.py",
           "                    link_cycle[b, l, c] = cyc[b, l][c]\n", "                    link_cycle[b, l, c] = 0.0\n",
           "tests/test_fatigue.py", "snapshot",
           "the one-kernel state download leaves the cycle counter out of snapshots"),
    Mutant("fatigue-breaks-early", "tcement/fatigue.py",
           "return dmg[bc, l] >= unit", "return dmg[bc, l] >= unit // 1000",
           "tests/test_fatigue.py", "nothing_changes",
           "a link whose damage is still under 1 (a thousandth) breaks: fatigue changes the run"),
    Mutant("drive-displacement-bias", "tcement/step_funcs.py",
           "D[bn, i] = ti.cast(p1 - p0, R)", "D[bn, i] = ti.cast(p1 - p0 + 1e-9, R)",
           "tests/test_drive.py", "does_not_shake",
           "a held foundation on a table that does not move still moves a little (not the bits of no table)"),
    Mutant("render-damage-of-broken-links", "tcement/render/drawing.py",
           "            dmg = _read_damages(src, self.nl)[cl]\n            intact = np.nonzero(ls[cl] == 0)[0]",
           "            dmg = _read_damages(src, self.nl)[cl]\n            intact = np.arange(len(cl))",
           "tests/test_render.py", "damage",
           "the damage colour mode colours the masses of broken links by their damage"),
    Mutant("render-damage-unread", "tcement/render/drawing.py",
           "return np.asarray(source.damages(), dtype=np.float64)[:nl]", "return np.zeros(nl)",
           "tests/test_render.py", "damage",
           "the damage colour mode never reads the simulation's damage"),
    Mutant("outputs-no-fatigue-cause", "tcement/simulation.py",
           'tired = self.damages() >= 1.0', 'tired = self.damages() > 1.0',
           "tests/test_fatigue_outputs.py", "breaks_metrics",
           "breaks.csv calls fatigue breaks overloads"),
    Mutant("sn-tool-counts-one-cycle-short", "tcement/fatigue_sn.py",
           "math.floor(at[l] * FREQUENCY + 0.75)", "math.floor(at[l] * FREQUENCY)",
           "tests/test_fatigue.py", "s_n_tool",
           "python -m tcement.fatigue_sn counts the peaks a link lasted one short"),
    Mutant("outcome-t-collapse-last-frame", "tcement/run/outcome.py",
           'out["t_collapse"] = float(apart[0]) if apart else None', 'out["t_collapse"] = float(apart[-1]) if apart else None',
           "tests/test_fatigue_outputs.py", "breaks_metrics",
           "t_collapse is the last frame in pieces, not the first"),
    Mutant("metrics-mean-damage-over-all-links", "tcement/run/outcome.py",
           '"mean_damage": float(dmg.mean()) if len(dmg) else 0.0', '"mean_damage": float(dmg.max()) if len(dmg) else 0.0',
           "tests/test_fatigue_outputs.py", "trajectory_and_vtk",
           "metrics.csv's mean_damage is the largest damage"),
]


def _tree_files(root: Path) -> list:
    """Tracked files and untracked ones git does not ignore (the working tree as the user sees it)."""
    p = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=root,
                       capture_output=True, check=True)
    return [f for f in p.stdout.decode().split("\0") if f and (root / f).is_file()]


def copy_tree(root: Path, dest: Path) -> None:
    for rel in _tree_files(root):
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, target)


def _pytest(tree: Path, m: Mutant, timeout: float) -> tuple:
    """(returncode or None on timeout, seconds, last lines of the output) of the mutant's test in ``tree``."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-n", "0", "-p", "no:cacheprovider", m.test]
    if m.select:
        cmd += ["-k", m.select]
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1", PYTHONDONTWRITEBYTECODE="1")
    env.pop("TCEMENT_DEBUG", None)
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, time.perf_counter() - t0, ""
    lines = [ln.strip() for ln in (p.stdout + p.stderr).splitlines() if ln.strip()]
    # what failed: pytest's first "E ..." line (the assertion) and its short summary line
    said = ([" ".join(ln.split()) for ln in lines if ln.startswith("E ")][:1]
            + [ln for ln in lines if ln.startswith("FAILED")][:1])
    return p.returncode, time.perf_counter() - t0, " | ".join(said or lines[-2:])[:400]


def check_texts(mutants) -> dict:
    """name -> None when the mutant's text occurs exactly once in the tree's file, else why not."""
    out = {}
    for m in mutants:
        path = ROOT / m.file
        if not path.is_file():
            out[m.name] = f"{m.file}: no such file"
            continue
        n = path.read_text(encoding="utf-8").count(m.old)
        out[m.name] = None if n == 1 else f"{m.file}: the text occurs {n} times, not once"
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Apply deliberate bugs one at a time to a copy of the tree and "
                                             "report whether the named test catches each.")
    ap.add_argument("names", nargs="*", help="mutants to run (default: all)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--no-baseline", action="store_true", help="skip running each test on the unchanged copy")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds for one test run (default 900)")
    ap.add_argument("--keep", action="store_true", help="keep the scratch copy")
    ns = ap.parse_args(argv)
    by_name = {m.name: m for m in MUTANTS}
    unknown = [n for n in ns.names if n not in by_name]
    if unknown:
        ap.error(f"unknown mutant {unknown[0]!r}; --list shows them")
    chosen = [by_name[n] for n in ns.names] if ns.names else list(MUTANTS)
    if ns.list:
        for m in chosen:
            sel = f" -k {m.select}" if m.select else ""
            print(f"{m.name:38s} {m.file:32s} {m.test}{sel}\n{'':38s} {m.why}")
        return 0
    stale = check_texts(chosen)
    scratch = Path(tempfile.mkdtemp(prefix="tcement-mutants-"))
    results = []
    try:
        copy_tree(ROOT, scratch)
        print(f"mutants: {len(chosen)} in a copy of {ROOT} at {scratch}", flush=True)
        baseline = {}
        if not ns.no_baseline:
            for m in chosen:
                key = (m.test, m.select)
                if key in baseline or stale[m.name]:
                    continue
                rc, sec, tail = _pytest(scratch, m, ns.timeout)
                baseline[key] = rc == 0
                print(f"baseline {m.test}{' -k ' + m.select if m.select else ''}: "
                      f"{'passes' if rc == 0 else 'FAILS'} ({sec:.0f} s)"
                      + ("" if rc == 0 else f": {tail}"), flush=True)
        for m in chosen:
            if stale[m.name]:
                results.append((m, "stale", 0.0, stale[m.name]))
            elif baseline.get((m.test, m.select), True) is False:
                results.append((m, "error", 0.0, "the test fails without the mutant"))
            else:
                path = scratch / m.file
                original = path.read_text(encoding="utf-8")
                path.write_text(original.replace(m.old, m.new), encoding="utf-8")
                try:
                    rc, sec, tail = _pytest(scratch, m, ns.timeout)
                finally:
                    path.write_text(original, encoding="utf-8")
                verdict = {None: "timeout", 0: "MISSED", 1: "caught"}.get(rc, "error")
                results.append((m, verdict, sec, tail))
            m_, verdict, sec, why = results[-1]
            print(f"{verdict:8s} {m.name:38s} {m.test}{' -k ' + m.select if m.select else ''} ({sec:.0f} s)"
                  + (f": {why}" if why else ""), flush=True)
    finally:
        if ns.keep:
            print(f"scratch copy kept: {scratch}")
        else:
            shutil.rmtree(scratch, ignore_errors=True)
    caught = sum(1 for r in results if r[1] == "caught")
    print(f"mutants: {caught} of {len(results)} caught"
          + "".join(f"; {sum(1 for r in results if r[1] == v)} {v}" for v in ("MISSED", "stale", "error", "timeout")
                    if any(r[1] == v for r in results)))
    return 0 if caught == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
