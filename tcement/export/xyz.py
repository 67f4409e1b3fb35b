"""Extended XYZ (OVITO, ASE): one text file, every selected frame one after the other.

Each frame: the count of masses shown (the ground's hidden mass is left out), then a comment line
``Properties=species:S:1:pos:R:3:velo:R:3:fragment:I:1:atom:I:1:mass:R:1:Z:I:1 Time=<s since
release> step=<step> frame=<trajectory frame> pbc="F F F"``, then one line per mass: its atom's
catalogue name as species, position (m), velocity (m/s), fragment id (-1: support), atom id, mass
(kg) and Z = 0 (no chemical element; ASE reads the masses as its dummy element X, OVITO takes the
species names as particle types). Floats are written with 9 significant digits, which is exact
for the trajectory's float32 values.
"""

from __future__ import annotations

import numpy as np

PROPERTIES = "species:S:1:pos:R:3:velo:R:3:fragment:I:1:atom:I:1:mass:R:1:Z:I:1"


def _species(name: str) -> str:
    s = "_".join(str(name).split())
    return s or "X"


def write_xyz(traj, frames, path) -> None:
    """Write the frames ``frames`` (indices) of ``traj`` to ``path`` (extended XYZ)."""
    show = np.nonzero(~traj.hidden)[0]
    col = np.searchsorted(traj.atom_ids, traj.atom[show])
    names = np.array([_species(traj.atom_names[c]) for c in col], dtype=object)
    atom = traj.atom[show]
    mass = traj.mass[show]
    fixed_cols = [f" {int(a)} {m:.9g} 0" for a, m in zip(atom, mass)]
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        for k in frames:
            fr = traj.frame(int(k))
            x = fr["positions"][show].astype(np.float64)
            v = fr["velocities"][show].astype(np.float64)
            frag = fr["fragment"][col]
            fh.write(f"{len(show)}\n")
            fh.write(f'Properties={PROPERTIES} Time={fr["time"]:.9g} step={fr["step"]} frame={int(k)} '
                     f'pbc="F F F"\n')
            xs = np.char.mod("%.9g", np.concatenate([x, v], axis=1))
            lines = [f"{names[i]} {' '.join(xs[i])} {int(frag[i])}{fixed_cols[i]}\n" for i in range(len(show))]
            fh.writelines(lines)
