"""The medium-cement column of configs/column_breaks_in_three.yaml built in Python code.

Seven triple auto-piled hexagonal blocks nested in a column hang from an invisible ceiling block;
a heavy pendulum punches the middle block out and the column breaks into three parts.

    python examples/medium_column.py            # prints the fragments over time
    python examples/medium_column.py --check    # also builds the same scene from the YAML config and
                                                # checks that both give the same final state

Units: m, kg, s, N/m, N*s/m.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import tcement as tc
from tcement.atoms import stacking


def build(dt: float = 1e-4, precision: str = "f32"):
    mesh = 0.02
    block = tc.atoms.catalog()["hex_triple"](mesh=mesh, mass=0.01, stiffness=20000.0, damping=1.0, prestress=0.01)
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=1e-4)

    # the column: 7 nested blocks, lowest masses 1 cm above the ground, then a fixed ceiling block
    offsets = stacking.column_offsets(block, 8) + np.array([0.0, 0.0, 0.02])
    column = [b.add_atom(block, position=offsets[i]) for i in range(7)]
    ceiling = b.add_atom(block, position=offsets[7], fixed=True)
    b.hidden_masses.append(b.atom_masses(ceiling))

    # contacts between atoms (radius 1 cm: masses of different atoms touch at one mesh length)
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=10000.0, threshold=mesh, damping=0.5), radius=0.5 * mesh)
    b.add_ground(height=0.0, stiffness=20000.0, damping=5.0, friction=tc.DryFriction(static=0.6, kinetic=0.5))

    # the destroyer: 5 kg on a 30 cm rod, released at 45 degrees; its lowest point is level with the
    # middle layer of block 3 (z = 0.02 + 3 * 4 + 1 hcp layers = 0.232 m), on the row's middle
    # hexagon (y = sqrt 3 mesh), 4 mm inside contact with the column's -x face
    b.add_pendulum(pivot=(-0.046, 0.03464, 0.532), bob_mass=5.0, length=0.30,
                   angle=math.radians(45.0), plane="xz", bob_radius=0.02)

    # the instantaneous cement set: medium strength (4 N per link), ductile (30 % stretch);
    # the column's capital (top joint and the ceiling joint) reinforced
    medium = tc.Cement(stiffness=10000.0, damping=0.5, peak_ratio=1.02, break_ratio=1.30, free_ratio=1.35,
                       repulsion_stiffness=200.0)
    capital = tc.Cement(stiffness=20000.0, damping=0.5, peak_ratio=1.10, break_ratio=1.30, free_ratio=1.35,
                        repulsion_stiffness=400.0)
    b.cement(medium, contact_distance=0.021,
             regions=[(tc.Region(atoms=(ceiling,), any_atom=True), capital),
                      (tc.Region(atoms=(column[5], column[6])), capital)])
    return b.finalize(dt=dt, precision=precision, steps_per_launch=3), column


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=0.9, help="simulated time, s")
    ap.add_argument("--check", action="store_true", help="compare with configs/column_breaks_in_three.yaml")
    a = ap.parse_args(argv)
    sim, column = build()
    frame = int(round(0.04 / sim.dt))
    last = None
    while sim.time < a.duration - 1e-9:
        sim.step(frame)
        frags = sim.fragments()
        att = set(sim.attached_to_supports())
        desc = " ".join(("ceiling+" if set(g) & att else "") + "".join(str(column.index(x)) for x in g)
                        for g in frags)
        if desc != last:
            print(f"t = {sim.time:.2f} s: {len(frags)} fragment(s): {desc}  ({sim.broken_links()} broken links)")
            last = desc
    print(f"{sim.mass_count} masses, {sim.link_count} links, {sim.steps} steps")
    if a.check:
        cfg = tc.load_config(Path(__file__).resolve().parents[1] / "configs" / "column_breaks_in_three.yaml",
                             [f"simulation.duration={a.duration}"])
        ref = tc.build_scene(cfg)
        ref.step(sim.steps)
        same = np.array_equal(ref.positions(), sim.positions())
        print(f"same final state as tc.build_scene(config): {same}")
        return 0 if same else 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
