"""Lineic atom: the stem / helix of Luciani & Godard 1997 (section 3.2, figure 4).

The stem grows one tetrahedron at a time: every new mass is linked to the three masses before
it (mass i to i-1, i-2 and i-3), closing a regular tetrahedron on the last face. Glued face to
face this way, regular tetrahedra wind into the Boerdijk-Coxeter helix: mass i sits at angle
i * arccos(-2/3) (about 131.8 degrees) on a cylinder of radius 3 sqrt(3) / 10 and rises
1 / sqrt(10) per mass, all 3n - 6 links one mesh length long. Such a chain is just rigid
(isostatic), but every new mass could equally have been put on the other side of its face, so
the chain has many rest shapes and is soft in bending.

The prestressing link joins the two end masses. It is the only redundant link, so the network
has exactly one self-stress; we take the sign where this link is a strut (compression, rest
length longer than the ends' distance), which puts the stem as a whole in tension, like a bow
string reversed. That selects the straight helix as the one rest shape and stiffens its bending
modes. The other sign (a string pulling the ends together, stem in compression) makes a
100-mass stem buckle: its stiffness gets negative eigenvalues. The axis is z, mass 0 at z = 0.
"""

from __future__ import annotations

import numpy as np

from .base import Atom, check_positive, make_atom
from .volumic import DEFAULT_DAMPING, DEFAULT_PRESTRESS, DEFAULT_STIFFNESS

__all__ = ["helix", "HELIX_TWIST", "HELIX_RADIUS", "HELIX_RISE"]

#: Turn per mass of the Boerdijk-Coxeter helix (rad).
HELIX_TWIST = float(np.arccos(-2.0 / 3.0))
#: Radius of the cylinder holding the masses, mesh units.
HELIX_RADIUS = float(3.0 * np.sqrt(3.0) / 10.0)
#: Rise per mass along the axis, mesh units.
HELIX_RISE = float(1.0 / np.sqrt(10.0))


def helix(n_masses: int = 100, mesh: float = 0.01, mass: float = 0.01, stiffness: float | None = None,
          damping: float | None = None, prestress: float | None = None) -> Atom:
    """Helix / stem of ``n_masses`` (>= 5) masses: 3n - 6 unit links plus one prestressing link
    between the end masses (3n - 5 links in all; 295 for the default 100 masses).

    mesh (m): tetrahedron edge; mass (kg) per point; stiffness (N/m), damping (N*s/m) per link;
    prestress: largest relative strain of a link in the self-stress (the chain links carry the
    largest; the long prestressing link has a much smaller strain). Anchors: "start" (masses 0-2),
    "end" (the last 3), "prestress_ends" (0 and n - 1).
    """
    if isinstance(n_masses, bool) or not isinstance(n_masses, (int, np.integer)):
        raise ValueError(f"n_masses must be an integer, got {n_masses!r}")
    n = int(n_masses)
    if n < 5:
        raise ValueError(f"n_masses must be >= 5 (a prestressing link needs two tetrahedra), got {n}")
    check_positive(mesh, "mesh", "m")
    k = DEFAULT_STIFFNESS if stiffness is None else stiffness
    z = DEFAULT_DAMPING if damping is None else damping
    ps = DEFAULT_PRESTRESS if prestress is None else prestress
    i = np.arange(n)
    pts = np.column_stack([HELIX_RADIUS * np.cos(i * HELIX_TWIST), HELIX_RADIUS * np.sin(i * HELIX_TWIST),
                           i * HELIX_RISE])
    links = [(a, a + d) for a in range(n) for d in (1, 2, 3) if a + d < n]
    links.append((0, n - 1))
    links = np.array(sorted(links), dtype=np.int64)
    template = np.zeros(len(links))
    template[np.flatnonzero((links[:, 0] == 0) & (links[:, 1] == n - 1))] = -1.0  # a strut
    anchors = {"start": np.arange(3), "end": np.arange(n - 3, n), "prestress_ends": np.array([0, n - 1])}
    return make_atom("helix", pts, links, mesh, mass, k, z, ps, template, anchors)
