"""Where to put copies of an atom so that they pile up and nest (pure numpy, metres).

* lego: a brick goes straight on top at height 2 + sqrt 2 mesh lengths. Its bottom face then
  lies sqrt 2 / 2 above the studs below, and every stud is the centre of an octahedron of unit
  links' length: 4 top-face masses of its own brick under it, the 4 corners of a bottom-face
  square (a "hollow") of the brick above over it. Bricks side by side in a row are 5 mesh lengths
  apart (a 1-mesh gap, the same as the lattice pitch). A running bond (each row shifted
  against the one below) must keep the lattice, so the shift is 2 mesh lengths, not the 2.5 of
  half a brick: then every stud, including those under a joint, sits in a unit square of masses.
* hex_autopiled, hex_triple: the copy goes 4 hcp layers up (4 sqrt(2/3) mesh lengths). The key
  layer of the lower block is then the hollow layer B between its top hexagon and the next
  block's bottom hexagon: each key mass touches 3 masses of the upper hexagon at one mesh length.
* hex_compact (no key): the copy goes 3 layers up and is shifted by one hollow vector, so its
  bottom hexagon sits in the hollows of the top hexagon below.
* cube, parallelepiped, lath: face on face, one mesh length apart (no interlocking).
* helix: no stacking (ValueError).
"""

from __future__ import annotations

import numpy as np

from .base import Atom, check_positive
from .volumic import HCP_LAYER

__all__ = ["stack_offset", "column_offsets", "row_pitch", "running_bond_offsets", "nesting_contacts",
           "LEGO_PITCH", "LEGO_BOND_SHIFT"]

#: Distance between neighbouring lego bricks of one row (mesh units): 4 long + a 1-mesh gap.
LEGO_PITCH = 5.0
#: Running-bond shift between successive rows of lego bricks (mesh units).
LEGO_BOND_SHIFT = 2.0


def _height(atom: Atom) -> float:
    z = atom.positions[:, 2]
    return float(z.max() - z.min()) / atom.mesh


def stack_offset(atom: Atom) -> np.ndarray:
    """Translation (m, local frame) placing a copy of ``atom`` on top of it, nested."""
    name = atom.name
    if name == "lego":
        body_h = float(np.max(atom.positions[atom.anchors["top"], 2]) - np.min(atom.positions[:, 2])) / atom.mesh
        return np.array([0.0, 0.0, (body_h + np.sqrt(2.0)) * atom.mesh])
    if name in ("hex_autopiled", "hex_triple"):
        return np.array([0.0, 0.0, 4.0 * HCP_LAYER * atom.mesh])
    if name == "hex_compact":
        return np.array([0.5, np.sqrt(3.0) / 6.0, 3.0 * HCP_LAYER]) * atom.mesh
    if name in ("cube", "parallelepiped", "lath"):
        return np.array([0.0, 0.0, (_height(atom) + 1.0) * atom.mesh])
    raise ValueError(f"atom {name!r} has no stacking rule (stackable: lego, hex_autopiled, hex_triple, "
                     "hex_compact, cube, parallelepiped, lath)")


def column_offsets(atom: Atom, count: int) -> np.ndarray:
    """(count, 3) translations (m) of a column of ``count`` nested copies, the first at 0."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count!r}")
    return np.arange(int(count))[:, None] * stack_offset(atom)[None, :]


def row_pitch(atom: Atom) -> float:
    """Distance (m) between neighbouring lego bricks in a row (x direction)."""
    if atom.name != "lego":
        raise ValueError(f"row_pitch is defined for lego bricks, not {atom.name!r}")
    return LEGO_PITCH * atom.mesh


def running_bond_offsets(atom: Atom, per_row: int, rows: int, shift: float | None = None) -> np.ndarray:
    """(rows * per_row, 3) translations (m) of lego bricks laid in a running bond, row by row.

    Brick c of row r goes to x = c * 5 + (r % 2) * shift, z = r * (2 + sqrt 2) (mesh units).
    ``shift`` (mesh units, default 2) must be a whole number so studs stay in the hollows.
    """
    if atom.name != "lego":
        raise ValueError(f"running bond is defined for lego bricks, not {atom.name!r}")
    for v, nm in ((per_row, "per_row"), (rows, "rows")):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{nm} must be an integer >= 1, got {v!r}")
    s = LEGO_BOND_SHIFT if shift is None else check_positive(shift, "shift", "(mesh units)")
    if abs(s - round(s)) > 1e-9:
        raise ValueError(f"shift must be a whole number of mesh lengths (studs must meet hollows), got {shift!r}")
    up = stack_offset(atom)[2]
    out = []
    for r in range(int(rows)):
        for c in range(int(per_row)):
            out.append((c * LEGO_PITCH * atom.mesh + (r % 2) * s * atom.mesh, 0.0, r * up))
    return np.array(out, dtype=np.float64)


def nesting_contacts(lower, upper, mesh: float, tol: float = 1e-6):
    """(min_distance_m, contacts) between two point sets, contacts being the (i_lower, j_upper)
    pairs within (1 + tol) mesh lengths."""
    a = np.asarray(lower, dtype=np.float64)
    b = np.asarray(upper, dtype=np.float64)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    ii, jj = np.nonzero(d <= (1.0 + tol) * mesh)
    return float(d.min()), np.column_stack([ii, jj])
