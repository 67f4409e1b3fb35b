"""Surfacic atom: the lath of Luciani & Godard 1997 (section 3.2, figure 3).

A flat board of 2 x 6 masses on a unit square grid in the plane z = 0, long side along x.
Every pair of masses is linked when its offset is (1, 0) or (0, 1) (length 1), (1, 1)
(sqrt 2), (2, 1) (sqrt 5) or (4, 1) (sqrt 17): 16 + 10 + 8 + 4 = 38 links. The long crossing
links make the board very stiff in its own plane without any extra rod. A sheet of springs has
no stiffness across its plane, though: the lath keeps 9 out-of-plane mechanisms (12 normal
displacements minus the 3 rigid ones).

Prestress changes that, and the lath is prestressed by default like every atom of the paper.
With the rule of :mod:`tcement.atoms.base` (the in-plane self-stress nearest to "unit links in
tension, longer links in compression"), the force densities t/L of the links form a positive
semi-definite stress matrix whose kernel is only the 3 rigid out-of-plane motions: the
geometric stiffness then holds all 9 bending mechanisms, like the tension of a drum skin. They
stay soft (about prestress * stiffness: ~1.6 N/m for the defaults, against ~10^3 N/m in the
plane), so the lath still bends easily but has one flat rest shape. ``prestress=0`` gives the
bare lath with its 9 mechanisms.
"""

from __future__ import annotations

from itertools import product

import numpy as np

from .base import Atom, make_atom, pairs_at_distances
from .volumic import DEFAULT_DAMPING, DEFAULT_PRESTRESS, DEFAULT_STIFFNESS

__all__ = ["lath", "LATH_LENGTHS"]

#: The lath's four link lengths, mesh units.
LATH_LENGTHS = (1.0, float(np.sqrt(2.0)), float(np.sqrt(5.0)), float(np.sqrt(17.0)))


def lath(mesh: float = 0.01, mass: float = 0.01, stiffness: float | None = None,
         damping: float | None = None, prestress: float | None = None) -> Atom:
    """Lath: 12 masses (2 x 6), 38 links, lengths 1, sqrt 2, sqrt 5, sqrt 17 mesh lengths.

    mesh (m), mass (kg) per point, stiffness (N/m), damping (N*s/m). prestress: largest relative
    link strain of the in-plane self-stress (default 0.01; 0 leaves 9 out-of-plane mechanisms).
    Anchors: "row0", "row1" (the two long edges, y = 0 and y = 1), "end0", "end1" (x = 0, x = 5).
    """
    k = DEFAULT_STIFFNESS if stiffness is None else stiffness
    z = DEFAULT_DAMPING if damping is None else damping
    prestress = DEFAULT_PRESTRESS if prestress is None else prestress
    pts = np.array([(x, y, 0.0) for x, y in product(range(6), range(2))], dtype=np.float64)
    links = pairs_at_distances(pts, LATH_LENGTHS)
    L = np.linalg.norm(pts[links[:, 0]] - pts[links[:, 1]], axis=1)
    template = np.where(L < 1 + 1e-9, 1.0, -1.0)
    anchors = {"row0": np.flatnonzero(pts[:, 1] == 0), "row1": np.flatnonzero(pts[:, 1] == 1),
               "end0": np.flatnonzero(pts[:, 0] == 0), "end1": np.flatnonzero(pts[:, 0] == 5)}
    return make_atom("lath", pts, links, mesh, mass, k, z, prestress, template, anchors)
