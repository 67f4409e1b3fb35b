"""Atom library: the unbreakable blocks of Luciani & Godard 1997 (section 3), as numpy arrays.

Each factory takes keyword parameters in SI units (``mesh`` in m, ``mass`` per point in kg,
``stiffness`` N/m, ``damping`` N*s/m per link, ``prestress`` as the largest relative link
strain) and returns an :class:`Atom` in its local frame. ``catalog()`` maps names to factories.

========================  ======  =====  =======================================
atom                      masses  links  distinct lengths (mesh units)
========================  ======  =====  =======================================
cube                           8     16  1, sqrt 3
parallelepiped                45    160  1, sqrt 3
lego                          53    192  1, sqrt 3
hex_compact                   17     61  1, sqrt 2, sqrt(8/3)
hex_autopiled                 20     70  1, sqrt 2, sqrt(8/3)
hex_triple                    52    202  1, sqrt 2, sqrt(8/3)  (paper: 191, see
                                         volumic.HEX_TRIPLE_LINK_NOTE)
lath                          12     38  1, sqrt 2, sqrt 5, sqrt 17
helix (n_masses=100)         100    295  1, end-to-end (31.3)
========================  ======  =====  =======================================

Prestress (rule in :mod:`tcement.atoms.base`) and rigidity (:mod:`tcement.atoms.analysis`,
table in :data:`tcement.atoms.analysis.REPORT`, printed by ``python -m tcement.atoms.analysis``):
every default atom is rigid, its stiffness having exactly 6 zero eigenvalues and none negative.
The cube and the parallelepiped (3 mechanisms each) and the lath (9 out-of-plane mechanisms)
owe it to their prestress, which must have the rule's sign (short links in tension, long ones
in compression): the other sign makes those modes unstable. Lego, the hexagonal blocks and the
helix are rigid without prestress; the helix's prestressing end-to-end strut selects one rest
shape and stiffens its bending. Stacking helpers are in :mod:`tcement.atoms.stacking`.
"""

from .base import Atom, pairs_at_distances, prestress_rest_lengths, rigidity_matrix, self_stress_basis
from .lineic import helix
from .surfacic import lath
from .volumic import cube, hex_autopiled, hex_compact, hex_triple, lego, parallelepiped

__all__ = ["Atom", "catalog", "table", "format_counts", "cube", "parallelepiped", "lego", "hex_compact",
           "hex_autopiled", "hex_triple", "lath", "helix", "pairs_at_distances", "rigidity_matrix",
           "self_stress_basis", "prestress_rest_lengths"]


def catalog() -> dict:
    """Name -> factory for every atom (each factory takes keyword parameters only)."""
    return {
        "cube": cube,
        "parallelepiped": parallelepiped,
        "lego": lego,
        "hex_compact": hex_compact,
        "hex_autopiled": hex_autopiled,
        "hex_triple": hex_triple,
        "lath": lath,
        "helix": helix,
    }


def table() -> list[dict]:
    """One dict per default atom: name, masses, links, distinct_lengths (mesh units), for the CLI
    (``tcement atoms --json``)."""
    return [f().summary() for f in catalog().values()]


def format_counts(rows=None) -> str:
    """The atom table as aligned text (``tcement atoms``)."""
    rows = table() if rows is None else rows
    out = [f"{'atom':<16}{'masses':>7}{'links':>7}  distinct lengths (mesh units)"]
    for r in rows:
        lens = ", ".join(f"{x:.4g}" for x in r["distinct_lengths"])
        out.append(f"{r['name']:<16}{r['masses']:>7}{r['links']:>7}  {lens}")
    return "\n".join(out)
