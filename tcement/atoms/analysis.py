"""Linear stability of the atoms: stiffness matrix with prestress, zero and negative modes.

For a link (i, j) with unit vector u = (x_i - x_j)/d, length d, rest length L0, stiffness k and
tension f = k (d - L0) (> 0 when stretched), the 3x3 block is

    K_ij = k u u^T + (f / d) (I - u u^T),

added on the (i, i) and (j, j) diagonal blocks and subtracted on (i, j) and (j, i). The first
term is the elastic stiffness; the second the geometric (prestress) stiffness, which is what
holds the mechanisms of under-braced lattices. An atom is *rigid* when K has exactly 6 zero
eigenvalues (the rigid motions) and no negative one.

``python -m tcement.atoms.analysis`` prints the table in :data:`REPORT` (recomputed).
"""

from __future__ import annotations

import numpy as np

from .base import Atom

__all__ = ["stiffness_matrix", "zero_modes", "static_deflection", "eigen_table", "format_table",
           "verdict", "REPORT", "REPORT_TABLE", "RIGID_ATOMS", "NEEDS_PRESTRESS"]


def stiffness_matrix(positions, links, rest_lengths, stiffness) -> np.ndarray:
    """The (3n, 3n) tangent stiffness (N/m) at ``positions`` (m), prestress term included."""
    x = np.asarray(positions, dtype=np.float64)
    lk = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    L0 = np.broadcast_to(np.asarray(rest_lengths, dtype=np.float64), (lk.shape[0],))
    k = np.broadcast_to(np.asarray(stiffness, dtype=np.float64), (lk.shape[0],))
    n = x.shape[0]
    K = np.zeros((3 * n, 3 * n))
    diff = x[lk[:, 0]] - x[lk[:, 1]]
    d = np.linalg.norm(diff, axis=1)
    u = diff / d[:, None]
    f = k * (d - L0)
    eye = np.eye(3)
    for r, (i, j) in enumerate(lk):
        uu = np.outer(u[r], u[r])
        B = k[r] * uu + (f[r] / d[r]) * (eye - uu)
        si, sj = slice(3 * i, 3 * i + 3), slice(3 * j, 3 * j + 3)
        K[si, si] += B
        K[sj, sj] += B
        K[si, sj] -= B
        K[sj, si] -= B
    return K


def _eigs(atom: Atom, prestressed=True) -> np.ndarray:
    if prestressed == "reversed":  # the same self-stress with the opposite sign
        rest = 2.0 * atom.geometric_lengths - atom.rest_lengths
    else:
        rest = atom.rest_lengths if prestressed else atom.geometric_lengths
    K = stiffness_matrix(atom.positions, atom.links, rest, atom.stiffness)
    return np.linalg.eigvalsh(K)


def zero_modes(atom: Atom, tol: float = 1e-9, prestressed=True) -> tuple[int, int]:
    """(near-zero, negative) eigenvalue counts of the atom's stiffness at its rest shape.

    An eigenvalue is near zero when |lambda| <= tol * lambda_max and negative below
    -tol * lambda_max. prestressed=False uses the geometric lengths as rest lengths (no prestress);
    prestressed="reversed" flips the sign of the prestress (L0' = 2 L - L0).
    """
    w = _eigs(atom, prestressed)
    scale = tol * float(np.max(np.abs(w)))
    return int(np.sum(np.abs(w) <= scale)), int(np.sum(w < -scale))


def static_deflection(atom: Atom, fixed, gravity=(0.0, 0.0, -9.81)) -> float:
    """Largest displacement (m) of the linearised atom under its weight with masses ``fixed``
    held; inf if the supported atom is a mechanism."""
    fixed = np.zeros(atom.n_masses, bool) if fixed is None else np.asarray(fixed)
    if fixed.dtype != bool:
        m = np.zeros(atom.n_masses, bool)
        m[fixed] = True
        fixed = m
    K = stiffness_matrix(atom.positions, atom.links, atom.rest_lengths, atom.stiffness)
    F = (atom.masses[:, None] * np.asarray(gravity, dtype=np.float64)[None, :]).reshape(-1)
    free = np.repeat(~fixed, 3)
    Kf = K[np.ix_(free, free)]
    w = np.linalg.eigvalsh(Kf)
    if w.min() <= 1e-9 * w.max():
        return float("inf")
    u = np.linalg.solve(Kf, F[free])
    return float(np.max(np.linalg.norm(u.reshape(-1, 3), axis=1)))


def eigen_table(atoms=None, tol: float = 1e-9) -> list[dict]:
    """One row per atom (default parameters unless ``atoms`` is given): counts, near-zero and
    negative eigenvalue counts without and with prestress, the lowest non-rigid eigenvalue
    lambda_7 and the largest lambda_max (N/m, with prestress)."""
    from . import catalog

    if atoms is None:
        atoms = [f() for f in catalog().values()]
    rows = []
    for a in atoms:
        z0, n0 = zero_modes(a, tol, prestressed=False)
        z1, n1 = zero_modes(a, tol, prestressed=True)
        z2, n2 = zero_modes(a, tol, prestressed="reversed")
        w = np.sort(_eigs(a, True))
        rows.append({"name": a.name, "masses": a.n_masses, "links": a.n_links,
                     "lengths": len(a.distinct_lengths()),
                     "zero_plain": z0, "neg_plain": n0, "zero_prestressed": z1, "neg_prestressed": n1,
                     "zero_reversed": z2, "neg_reversed": n2,
                     "prestress": a.prestress, "lambda7": float(w[6]), "lambda_max": float(w[-1])})
    return rows


def verdict(row) -> str:
    """A one-line verdict for an :func:`eigen_table` row: rigid without prestress, rigid only
    with it, mechanisms left, or unstable (negative eigenvalues)."""
    rigid_plain = row["zero_plain"] == 6 and row["neg_plain"] == 0
    rigid = row["zero_prestressed"] == 6 and row["neg_prestressed"] == 0
    if rigid and rigid_plain:
        return "rigid (prestress not needed)"
    if rigid:
        return f"needs prestress: {row['zero_plain'] - 6} mechanisms without it"
    if row["neg_prestressed"] == 0:
        return f"{row['zero_prestressed'] - 6} mechanisms left"
    return "UNSTABLE"


def format_table(rows) -> str:
    """The eigenvalue table as text (the layout of :data:`REPORT`)."""
    lines = [
        f"{'atom':<15}{'masses':>7}{'links':>6}{'lens':>5} | {'no prestress':>12} | {'prestressed':>11} |"
        f" {'reversed':>9} | {'lambda_7':>9} | verdict",
        f"{'':<33} | {'zero  neg':>12} | {'zero  neg':>11} | {'zero neg':>9} | {'(N/m)':>9} |",
    ]
    for r in rows:
        lam7 = r["lambda7"]
        lines.append(
            f"{r['name']:<15}{r['masses']:>7}{r['links']:>6}{r['lengths']:>5} | {r['zero_plain']:>7}{r['neg_plain']:>5}"
            f" | {r['zero_prestressed']:>6}{r['neg_prestressed']:>5} | {r['zero_reversed']:>4}{r['neg_reversed']:>5}"
            f" | {lam7:>9.3g} | {verdict(r)}")
    return "\n".join(lines)


#: Atoms whose default (prestressed) stiffness has exactly 6 zero eigenvalues and none negative.
RIGID_ATOMS = ("cube", "parallelepiped", "lego", "hex_compact", "hex_autopiled", "hex_triple", "lath", "helix")
#: Atoms with mechanisms (extra zero eigenvalues) unless prestressed, and how many.
NEEDS_PRESTRESS = {"cube": 3, "parallelepiped": 3, "lath": 9}

#: Eigenvalue table of the default atoms (mesh 1 cm, 10 g masses, k = 2000 N/m, prestress 0.01),
#: as printed by ``python -m tcement.atoms.analysis``; a test checks it against a recomputation.
#: "zero": |lambda| <= 1e-9 lambda_max (6 = rigid motions only); "neg": negative eigenvalues;
#: "reversed": the same self-stress with the opposite sign; lambda_7: lowest non-rigid eigenvalue.
REPORT_TABLE = """\
atom            masses links lens | no prestress | prestressed |  reversed |  lambda_7 | verdict
                                  |    zero  neg |   zero  neg |  zero neg |     (N/m) |
cube                 8    16    2 |       9    0 |      6    0 |    6    3 |        80 | needs prestress: 3 mechanisms without it
parallelepiped      45   160    2 |       9    0 |      6    0 |    6    3 |      68.1 | needs prestress: 3 mechanisms without it
lego                53   192    2 |       6    0 |      6    0 |    6    0 |       175 | rigid (prestress not needed)
hex_compact         17    61    3 |       6    0 |      6    0 |    6    0 |       443 | rigid (prestress not needed)
hex_autopiled       20    70    3 |       6    0 |      6    0 |    6    0 |       269 | rigid (prestress not needed)
hex_triple          52   202    3 |       6    0 |      6    0 |    6    0 |        60 | rigid (prestress not needed)
lath                12    38    4 |      15    0 |      6    0 |    6    9 |      1.56 | needs prestress: 9 mechanisms without it
helix              100   295    2 |       6    0 |      6    0 |    6    3 |      0.38 | rigid (prestress not needed)"""

REPORT = REPORT_TABLE + """

Which atoms need prestress: the cube and the parallelepiped (3 mechanisms each: edges and body
diagonals brace a cubic cell with one redundant link too many and three too few), and the lath
for its 9 out-of-plane mechanisms. Their prestress must have the sign of the rule (mesh-length
links in tension, longer links in compression): the reversed sign turns the mechanisms into
unstable modes (3 negative eigenvalues for the cubic blocks, 9 for the lath). Lego (its studs
brace the top face), the three hexagonal blocks and the helix are rigid without prestress and
keep 6 zero eigenvalues with it. The helix's prestressing link is a strut between its ends: as a
string (the reversed sign) it makes the 100-mass stem buckle (3 negative eigenvalues).
Prestress-held modes are soft (lambda_7 is a fraction of k) and, being link rotations rather
than stretches, are not damped by the links' dashpots: a medium viscosity damps them.
"""


def main() -> None:
    print(format_table(eigen_table()))
    print(REPORT[len(REPORT_TABLE):])


if __name__ == "__main__":
    main()
