"""f64 tcement against LAMMPS on the same spring lattice, step for step (needs the optional
extra ``peers``: ``pip install -e '.[peers]'``; skipped with its reason without it).

LAMMPS integrates with velocity Verlet (``fix nve``), tcement with the summed form of position
Verlet; in exact arithmetic both give the same positions when X(-1) = X(0) - v0 T + T^2 a0 / 2.
Over 2,000 steps of a jittered 4x4x4 lattice (harmonic bonds, ``K = k / 2``) they must agree to
about 1e-12 m: what is left is rounding in two different orders of operations.
"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from tcement.bench.peers import lammps_available

STEPS = 2000


def _lattice():
    from tcement.bench.cases import DT, MASS, SPACING, STIFFNESS
    from tcement.lattice import cubic_lattice

    pos, pairs = cubic_lattice(4, 4, 4, spacing=SPACING)
    x0 = pos + np.random.default_rng(0).normal(0.0, 1e-4, pos.shape)
    d = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    rest = np.where(d < 1.5 * SPACING, SPACING, SPACING * np.sqrt(3.0))  # the two lengths, exactly
    return x0, pairs, rest, DT, MASS, STIFFNESS


LAMMPS_SCRIPT = textwrap.dedent('''
    import json, os, sys, tempfile
    import numpy as np
    from lammps import lammps
    spec = json.load(open(sys.argv[1]))
    x = spec["x"]; xa = np.array(x); pairs = np.array(spec["pairs"]); rest = np.array(spec["rest"])
    lengths = sorted(set(rest.tolist()))
    btype = [lengths.index(r) + 1 for r in rest.tolist()]
    lo, hi = (xa.min(0) - 0.05).tolist(), (xa.max(0) + 0.05).tolist()
    lines = ["tcement agreement lattice", "", f"{len(x)} atoms", f"{len(pairs)} bonds", "1 atom types",
             f"{len(lengths)} bond types", ""]
    lines += [f"{lo[k]!r} {hi[k]!r} {a}lo {a}hi" for k, a in enumerate("xyz")]
    lines += ["", "Masses", "", f"1 {spec['mass']!r}", "", "Atoms # bond", ""]
    lines += [f"{i + 1} 1 1 {p[0]!r} {p[1]!r} {p[2]!r}" for i, p in enumerate(x)]
    lines += ["", "Bonds", ""] + [f"{k + 1} {t} {a + 1} {b + 1}" for k, ((a, b), t) in enumerate(zip(pairs, btype))]
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "l.data")
        open(data, "w").write("\\n".join(lines) + "\\n")
        L = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        cmds = ["units si", "atom_style bond", "boundary s s s", "atom_modify map array", f"read_data {data}",
                "pair_style zero 0.0001", "pair_coeff * *", "bond_style harmonic"]
        cmds += [f"bond_coeff {k + 1} {spec['k'] / 2!r} {r!r}" for k, r in enumerate(lengths)]
        cmds += ["special_bonds lj/coul 1.0 1.0 1.0", "comm_modify cutoff 0.1", "neighbor 0.001 bin",
                 "fix integrate all nve", f"timestep {spec['dt']!r}", "thermo 0", f"run {spec['steps']}"]
        for c in cmds:
            L.command(c)
        out = np.ctypeslib.as_array(L.gather_atoms("x", 1, 3)).reshape(-1, 3)
        np.save(sys.argv[2], out)
        L.close()
''')


@pytest.mark.skipif(lammps_available() is not None, reason=str(lammps_available()))
def test_f64_matches_lammps_over_2000_steps(tmp_path):
    import tcement as tc

    x0, pairs, rest, dt, mass, k = _lattice()
    spec = {"x": x0.tolist(), "pairs": pairs.tolist(), "rest": rest.tolist(), "dt": dt, "mass": mass,
            "k": k, "steps": STEPS}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    (tmp_path / "run.py").write_text(LAMMPS_SCRIPT)
    env = dict(os.environ, LD_LIBRARY_PATH=os.path.join(sys.prefix, "lib"))
    subprocess.run([sys.executable, str(tmp_path / "run.py"), str(tmp_path / "spec.json"),
                    str(tmp_path / "x.npy")], check=True, env=env, timeout=300)
    x_lmp = np.load(tmp_path / "x.npy")

    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_masses(x0, np.full(len(x0), mass))
    b.add_links(pairs, tc.ViscoElastic(stiffness=k, damping=0.0), rest_lengths=rest)
    sim = b.finalize(dt=dt, precision="f64", execution="serial")
    # X(-1) from velocity Verlet's start (v0 = 0): X(0) + T^2 a0 / 2
    dx = x0[pairs[:, 0]] - x0[pairs[:, 1]]
    d = np.linalg.norm(dx, axis=1)
    f = (-k * (d - rest) / d)[:, None] * dx
    F = np.zeros_like(x0)
    np.add.at(F, pairs[:, 0], f)
    np.add.at(F, pairs[:, 1], -f)
    sim.set_positions(x0, previous=x0 + 0.5 * dt * dt * F / mass)
    sim.step(STEPS)
    x = sim.positions()
    moved = np.abs(x_lmp - x0).max()
    assert moved > 1e-5  # the lattice really vibrates (0.1 mm jitter)
    assert np.abs(x - x_lmp).max() < 1e-12, np.abs(x - x_lmp).max()
