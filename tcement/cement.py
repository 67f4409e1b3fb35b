"""The construction stage of the "instantaneous cement set" and fragment analysis (numpy only).

Cementing (Luciani & Godard 1997, section 4.1): between two steps, every pair of masses that
belong to different atoms (or, for recursive construction, to different components) and lie
within a contact distance gets a cement link whose rest length is their current distance
(property P2). The link's four-zone force law is in :class:`tcement.links.Cement` and the kernels.

Fragments: atoms are nodes, intact cement links are edges; connected components of that graph,
with fixed supports and environment parts (ground, pendulum) left out, are the fragments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import links as L
from .neighbours import pairs_within  # noqa: F401  (tcement.cement.pairs_within: the contacts use it too)


@dataclass(frozen=True)
class Region:
    """Selects cement links: by a box (lo, hi corners in m) holding the link's midpoint, and/or
    by atom ids (a link is selected when both its atoms are in the set, or with ``any_atom``
    when at least one is). Both criteria must hold when both are given."""

    box: tuple | None = None
    atoms: tuple | None = None
    any_atom: bool = False

    def __post_init__(self):
        if self.box is not None:
            b = np.asarray(self.box, dtype=np.float64)
            if b.shape != (2, 3) or not np.all(np.isfinite(b)) or np.any(b[0] > b[1]):
                raise ValueError(f"Region.box must be ((x0, y0, z0), (x1, y1, z1)) with lo <= hi, got {self.box!r}")
        if self.box is None and self.atoms is None:
            raise ValueError("Region needs a box, atoms, or both")

    def select(self, positions, atom_of_mass, pairs) -> np.ndarray:
        mask = np.ones(len(pairs), bool)
        if self.box is not None:
            lo, hi = np.asarray(self.box, dtype=np.float64)
            mid = 0.5 * (positions[pairs[:, 0]] + positions[pairs[:, 1]])
            mask &= np.all((mid >= lo) & (mid <= hi), axis=1)
        if self.atoms is not None:
            s = np.asarray(list(self.atoms), dtype=np.int64)
            a = np.isin(atom_of_mass[pairs[:, 0]], s)
            b = np.isin(atom_of_mass[pairs[:, 1]], s)
            mask &= (a | b) if self.any_atom else (a & b)
        return mask


def candidate_pairs(builder, positions, contact_distance, atoms=None, atom_pairs=None,
                    between="atoms") -> np.ndarray:
    """Mass pairs to cement: closer than ``contact_distance``, in different atoms (or different
    components with ``between="components"``), not both fixed, not in an environment part, and
    restricted to ``atoms`` (both ends) or to the listed ``atom_pairs``."""
    if between not in ("atoms", "components"):
        raise ValueError(f"between must be 'atoms' or 'components', got {between!r}")
    cd = float(contact_distance)
    if not np.isfinite(cd) or cd <= 0:
        raise ValueError(f"contact_distance must be finite and > 0 m, got {contact_distance!r}")
    atom = builder.atom_ids()
    group = atom if between == "atoms" else builder.component_ids()
    fixed = builder.fixed()
    env = np.isin(atom, np.asarray(sorted(builder.environment_atoms), dtype=np.int64))
    eligible = ~env
    if atoms is not None:
        sel = np.asarray(list(atoms), dtype=np.int64)
        unknown = set(sel.tolist()) - set(np.unique(atom).tolist())
        if unknown:
            raise ValueError(f"cement: unknown atom ids {sorted(unknown)}")
        eligible &= np.isin(atom, sel)
    idx = np.nonzero(eligible)[0]
    p = pairs_within(positions[idx], cd)
    p = idx[p] if len(p) else p
    if not len(p):
        return p
    keep = group[p[:, 0]] != group[p[:, 1]]
    keep &= ~(fixed[p[:, 0]] & fixed[p[:, 1]])
    if atom_pairs is not None:
        ap = {(min(int(a), int(b)), max(int(a), int(b))) for a, b in atom_pairs}
        ai, aj = atom[p[:, 0]], atom[p[:, 1]]
        keep &= np.array([(min(a, b), max(a, b)) in ap for a, b in zip(ai, aj)], dtype=bool)
    return p[keep]


def add_cement(builder, params: L.Cement, contact_distance, positions=None, atoms=None, atom_pairs=None,
               regions=(), level: int = 1, between="atoms") -> np.ndarray:
    """Create the cement links on ``builder`` at ``positions`` (default: the builder's). Each
    ``(Region, Cement)`` in ``regions`` overrides the parameters of the links it selects (later
    entries win). Returns the new link indices."""
    if not isinstance(params, L.Cement):
        raise ValueError(f"cement parameters must be tc.Cement(...), got {params!r}")
    pos = builder.positions() if positions is None else np.asarray(positions, dtype=np.float64)
    pairs = candidate_pairs(builder, pos, contact_distance, atoms, atom_pairs, between)
    choice = np.zeros(len(pairs), np.int64)
    plist = [params]
    for r, p in regions:
        if not isinstance(r, Region) or not isinstance(p, L.Cement):
            raise ValueError("regions must be a list of (tc.Region, tc.Cement) pairs")
        plist.append(p)
        choice[r.select(pos, builder.atom_ids(), pairs)] = len(plist) - 1
    out = []
    for c, p in enumerate(plist):
        sel = pairs[choice == c]
        if len(sel):
            d = np.linalg.norm(pos[sel[:, 0]] - pos[sel[:, 1]], axis=1)
            out.append(builder.add_links(sel, p, rest_lengths=d, level=level))
    return np.sort(np.concatenate(out)) if out else np.zeros(0, np.int64)


def connected_components(n_nodes: int, edges: np.ndarray) -> np.ndarray:
    """Component label (smallest node id of the component) of each node; union-find."""
    parent = np.arange(n_nodes)

    def find(a):
        root = a
        while parent[root] != root:
            root = parent[root]
        while parent[a] != root:
            parent[a], a = root, parent[a]
        return root

    for a, b in edges:
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            if ra < rb:
                parent[rb] = ra
            else:
                parent[ra] = rb
    return np.array([find(i) for i in range(n_nodes)])


def fragments(atom_of_mass: np.ndarray, cement_pairs: np.ndarray, intact: np.ndarray,
              exclude_atoms) -> list[list[int]]:
    """Fragments as sorted lists of atom ids: components of atoms over intact cement links,
    leaving out ``exclude_atoms`` (fixed supports, environment)."""
    atoms = np.unique(atom_of_mass)
    excl = set(int(a) for a in exclude_atoms)
    keep_atoms = np.array([a for a in atoms if int(a) not in excl], dtype=np.int64)
    if not len(keep_atoms):
        return []
    index = {int(a): k for k, a in enumerate(keep_atoms)}
    ap = atom_of_mass[cement_pairs[intact]] if len(cement_pairs) else np.zeros((0, 2), np.int64)
    if len(ap):
        ap = np.unique(np.sort(ap, axis=1), axis=0)
        ok = np.array([(int(a) in index) and (int(b) in index) and a != b for a, b in ap], dtype=bool)
        edges = np.array([[index[int(a)], index[int(b)]] for a, b in ap[ok]], dtype=np.int64).reshape(-1, 2)
    else:
        edges = np.zeros((0, 2), np.int64)
    lab = connected_components(len(keep_atoms), edges)
    groups: dict[int, list[int]] = {}
    for k, l in enumerate(lab):
        groups.setdefault(int(l), []).append(int(keep_atoms[k]))
    return sorted(groups.values(), key=lambda g: (g[0], len(g)))
