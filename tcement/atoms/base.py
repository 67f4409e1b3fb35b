"""The :class:`Atom` container and the geometry helpers shared by every atom family.

An atom is an unbreakable block of point masses joined by visco-elastic links (Luciani & Godard
1997, section 3). Everything here is plain float64/int64 numpy: no Taichi. Units are SI
(m, kg, N/m, N*s/m); lengths "in mesh units" are divided by the atom's mesh length.

Prestress rule (used by every family, see :func:`prestress_rest_lengths`):

* The geometric lengths ``L`` are the distances in the drawn (rest) shape.
* A *self-stress* is a set of link tensions ``t`` in equilibrium at that shape: ``R^T t = 0``
  with ``R`` the rigidity matrix (one row per link, ``+u`` on mass i, ``-u`` on mass j). The
  self-stresses are the left null space of ``R``.
* Each family gives a *template* of signs (for the cubic lattices: ``+1`` = tension on the
  mesh-length edges, ``-1`` = compression on the body diagonals). The template is projected
  orthogonally onto the self-stress space; the projection ``s`` is a self-stress, and it is scaled
  so that the largest link strain ``|L - L0| / L`` equals ``prestress``.
* Rest lengths are ``L0 = L - t / k``: a link in tension rests shorter than it is drawn, one in
  compression rests longer. Because ``t`` is a self-stress, the drawn shape stays an equilibrium:
  the atom starts at rest, and the prestress only adds the geometric stiffness
  ``(t/d)(I - u u^T)`` that holds the mechanisms of under-braced lattices (the cube, the
  parallelepiped). The sign matters: with the opposite sign those mechanisms become unstable.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import numpy as np

__all__ = [
    "Atom",
    "pairs_at_distances",
    "rigidity_matrix",
    "self_stress_basis",
    "prestress_rest_lengths",
    "check_positive",
    "check_nonnegative",
]


# --------------------------------------------------------------------------- parameter checks
def _as_float(value, name: str) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def check_positive(value, name: str, unit: str = "") -> float:
    """Return ``value`` as a float, or raise ValueError unless it is finite and > 0."""
    v = _as_float(value, name)
    if v <= 0:
        raise ValueError(f"{name} must be > 0{' ' + unit if unit else ''}, got {value!r}")
    return v


def check_nonnegative(value, name: str, unit: str = "") -> float:
    """Return ``value`` as a float, or raise ValueError unless it is finite and >= 0."""
    v = _as_float(value, name)
    if v < 0:
        raise ValueError(f"{name} must be >= 0{' ' + unit if unit else ''}, got {value!r}")
    return v


def check_prestress(value) -> float:
    """Prestress is the largest relative link strain |L - L0| / L, in [0, 0.2)."""
    v = check_nonnegative(value, "prestress", "(relative strain)")
    if v >= 0.2:
        raise ValueError(f"prestress is a relative strain and must be < 0.2, got {value!r}")
    return v


# --------------------------------------------------------------------------- geometry helpers
def pairs_at_distances(points, distances, tol: float = 1e-9) -> np.ndarray:
    """All pairs (i < j) of ``points`` whose distance is one of ``distances`` (same units).

    Returned in lexicographic order as an (l, 2) int64 array.
    """
    p = np.asarray(points, dtype=np.float64)
    ds = np.asarray(distances, dtype=np.float64).reshape(-1)
    i, j = np.triu_indices(len(p), 1)  # lexicographic order
    d = np.linalg.norm(p[i] - p[j], axis=1)
    hit = np.any(np.abs(d[:, None] - ds[None, :]) < tol, axis=1)
    return np.column_stack([i[hit], j[hit]]).astype(np.int64).reshape(-1, 2)


def rigidity_matrix(positions, links) -> np.ndarray:
    """The (l, 3n) rigidity matrix: row r holds ``u`` at mass i and ``-u`` at mass j, with
    ``u = (x_i - x_j) / |x_i - x_j|``. ``R @ v`` is the first-order stretch rate of each link for
    velocities ``v`` (flattened (n, 3))."""
    x = np.asarray(positions, dtype=np.float64)
    lk = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    n = x.shape[0]
    R = np.zeros((lk.shape[0], 3 * n))
    diff = x[lk[:, 0]] - x[lk[:, 1]]
    u = diff / np.linalg.norm(diff, axis=1)[:, None]
    rows = np.arange(lk.shape[0])
    for c in range(3):
        R[rows, 3 * lk[:, 0] + c] = u[:, c]
        R[rows, 3 * lk[:, 1] + c] = -u[:, c]
    return R


def self_stress_basis(positions, links, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (l, m) of the self-stresses: link tensions t with ``R^T t = 0``."""
    R = rigidity_matrix(positions, links)
    if R.shape[0] == 0:
        return np.zeros((0, 0))
    U, S, _ = np.linalg.svd(R, full_matrices=True)
    rank = int(np.sum(S > rtol * max(S.max(), 1.0)))
    return U[:, rank:]


def prestress_rest_lengths(positions, links, stiffness, template, prestress: float):
    """Rest lengths ``L0 = L - t/k`` for the self-stress nearest to ``template`` (see module doc).

    Returns (rest_lengths, tensions). ``prestress`` is the largest relative strain |L-L0|/L;
    0, or a template orthogonal to every self-stress, gives ``L0 = L``.
    """
    x = np.asarray(positions, dtype=np.float64)
    lk = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    L = np.linalg.norm(x[lk[:, 0]] - x[lk[:, 1]], axis=1)
    k = np.broadcast_to(np.asarray(stiffness, dtype=np.float64), L.shape)
    if prestress == 0 or lk.shape[0] == 0:
        return L.copy(), np.zeros_like(L)
    tmpl = np.asarray(template, dtype=np.float64).reshape(-1)
    # orthogonal projection of the template onto the self-stresses (the left null space of R):
    # remove its component in the column space of R
    R = rigidity_matrix(x, lk)
    coef = np.linalg.lstsq(R, tmpl, rcond=1e-10)[0]
    s = tmpl - R @ coef
    if np.max(np.abs(s)) <= 1e-9 * max(np.max(np.abs(tmpl)), 1e-300):
        return L.copy(), np.zeros_like(L)
    strain = s / (k * L)
    t = s * (prestress / np.max(np.abs(strain)))
    return L - t / k, t


# --------------------------------------------------------------------------- the atom
def _rotation(rotation) -> np.ndarray:
    if rotation is None:
        return np.eye(3)
    try:
        R = np.asarray(rotation, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("rotation must be a 3x3 matrix of numbers or None") from None
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ValueError(f"rotation must be a finite 3x3 matrix, got shape {R.shape}")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-8) or np.linalg.det(R) < 0:
        raise ValueError("rotation must be a proper rotation matrix (R R^T = I, det R = +1)")
    return R


@dataclass
class Atom:
    """An unbreakable atom: point masses and visco-elastic links, in local coordinates.

    positions (n, 3) m, local frame (z up, lowest masses at z = 0 for the volumic atoms);
    masses (n,) kg; links (l, 2) int64 with i < j; rest_lengths (l,) m (prestressed);
    geometric_lengths (l,) m (the drawn distances, unprestressed); stiffness (l,) N/m;
    damping (l,) N*s/m; mesh: the mesh length in m (lengths in mesh units are x / mesh);
    anchors: named groups of mass indices ("bottom", "top", "studs", "key", ...), int64 arrays.
    Scalars given for masses, stiffness or damping are broadcast.
    """

    name: str
    positions: np.ndarray
    masses: np.ndarray
    links: np.ndarray
    rest_lengths: np.ndarray
    geometric_lengths: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    mesh: float
    anchors: dict = field(default_factory=dict)
    prestress: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"atom name must be a non-empty string, got {self.name!r}")
        self.mesh = check_positive(self.mesh, "mesh", "m")
        try:
            pos = np.array(self.positions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}: positions must be an (n, 3) array of numbers") from None
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 2:
            raise ValueError(f"{self.name}: positions must have shape (n, 3) with n >= 2, got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise ValueError(f"{self.name}: positions must be finite")
        n = pos.shape[0]
        self.positions = pos
        self.masses = self._per(self.masses, n, "masses", positive=True)
        try:
            lk = np.array(self.links, dtype=np.int64)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}: links must be an (l, 2) array of mass indices") from None
        if lk.ndim != 2 or lk.shape[1] != 2:
            raise ValueError(f"{self.name}: links must have shape (l, 2), got {lk.shape}")
        if lk.size and (lk.min() < 0 or lk.max() >= n):
            raise ValueError(f"{self.name}: a link refers to a mass outside 0..{n - 1}")
        if lk.size and np.any(lk[:, 0] >= lk[:, 1]):
            bad = lk[lk[:, 0] >= lk[:, 1]][0]
            raise ValueError(f"{self.name}: links must be ordered i < j, got ({bad[0]}, {bad[1]})")
        if len({(int(a), int(b)) for a, b in lk}) != lk.shape[0]:
            raise ValueError(f"{self.name}: duplicate links")
        self.links = lk
        nl = lk.shape[0]
        self.rest_lengths = self._per(self.rest_lengths, nl, "rest_lengths", positive=True)
        if self.geometric_lengths is None:
            self.geometric_lengths = np.linalg.norm(pos[lk[:, 0]] - pos[lk[:, 1]], axis=1)
        self.geometric_lengths = self._per(self.geometric_lengths, nl, "geometric_lengths", positive=True)
        self.stiffness = self._per(self.stiffness, nl, "stiffness", positive=True)
        self.damping = self._per(self.damping, nl, "damping", positive=False)
        anchors = {}
        for key, idx in dict(self.anchors or {}).items():
            a = np.array(idx, dtype=np.int64).reshape(-1)
            if a.size and (a.min() < 0 or a.max() >= n):
                raise ValueError(f"{self.name}: anchor {key!r} refers to a mass outside 0..{n - 1}")
            anchors[str(key)] = a
        self.anchors = anchors
        self.prestress = check_nonnegative(self.prestress, "prestress")

    def _per(self, value, count: int, what: str, positive: bool) -> np.ndarray:
        try:
            arr = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}: {what} must be numbers") from None
        if arr.ndim == 0:
            arr = np.full(count, float(arr))
        if arr.shape != (count,):
            raise ValueError(f"{self.name}: {what} must be a scalar or have shape ({count},), got {arr.shape}")
        if not np.all(np.isfinite(arr)) or (np.any(arr <= 0) if positive else np.any(arr < 0)):
            raise ValueError(f"{self.name}: {what} must be finite and {'> 0' if positive else '>= 0'}")
        return arr

    # ----------------------------------------------------------------- views
    @property
    def n_masses(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_links(self) -> int:
        return int(self.links.shape[0])

    @property
    def total_mass(self) -> float:
        return float(self.masses.sum())

    def size(self) -> float:
        """Diagonal of the axis-aligned bounding box of the masses (m)."""
        return float(np.linalg.norm(self.positions.max(axis=0) - self.positions.min(axis=0)))

    def lengths(self, positions=None) -> np.ndarray:
        """Current link lengths (m) for ``positions`` (default: the rest shape)."""
        x = self.positions if positions is None else np.asarray(positions, dtype=np.float64)
        return np.linalg.norm(x[self.links[:, 0]] - x[self.links[:, 1]], axis=1)

    def distinct_lengths(self, tol: float = 1e-6) -> np.ndarray:
        """Sorted distinct geometric link lengths, in mesh units (values closer than tol merge)."""
        v = np.sort(self.geometric_lengths / self.mesh)
        out: list[float] = []
        for x in v:
            if not out or x - out[-1] > tol:
                out.append(float(x))
        return np.array(out)

    def transformed(self, rotation=None, position=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Positions (n, 3) m after rotating about the local origin by ``rotation`` (3x3 proper
        rotation matrix, or None) and then translating by ``position`` (m)."""
        from ..transforms import as_vec3

        R = _rotation(rotation)
        return self.positions @ R.T + as_vec3(position, "position")

    def summary(self) -> dict:
        """name, masses, links, distinct_lengths (mesh units) as plain Python values."""
        return {
            "name": self.name,
            "masses": self.n_masses,
            "links": self.n_links,
            "distinct_lengths": [round(float(x), 6) for x in self.distinct_lengths()],
        }

    def add_to(self, builder, rotation=None, position=(0.0, 0.0, 0.0), fixed=None, velocities=None):
        """Place this atom into a :class:`tcement.SceneBuilder` (one atom id, visco-elastic links
        with this atom's stiffness, damping and prestressed rest lengths).

        Returns (mass_ids, link_ids) as int64 arrays of scene indices.
        """
        import tcement as tc  # the engine; imported lazily so the atom library stays numpy-only

        pos = self.transformed(rotation, position)
        atom_id = builder.new_atom_id(self.name) if hasattr(builder, "new_atom_id") else None
        ids = builder.add_masses(pos, self.masses, fixed=fixed, velocities=velocities, atom=atom_id)
        ids = np.asarray(ids, dtype=np.int64)
        lids = builder.add_links(ids[self.links], tc.ViscoElastic(stiffness=self.stiffness, damping=self.damping),
                                 rest_lengths=self.rest_lengths)
        return ids, np.asarray(lids, dtype=np.int64)


def make_atom(name, points_mesh, links, mesh, mass, stiffness, damping, prestress, template, anchors,
              ) -> Atom:
    """Build an :class:`Atom` from points in mesh units: scale, prestress, package."""
    mesh = check_positive(mesh, "mesh", "m")
    mass = check_positive(mass, "mass", "kg")
    k = check_positive(stiffness, "stiffness", "N/m")
    z = check_nonnegative(damping, "damping", "N*s/m")
    prestress = check_prestress(prestress)
    pos = np.asarray(points_mesh, dtype=np.float64) * mesh
    lk = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    L = np.linalg.norm(pos[lk[:, 0]] - pos[lk[:, 1]], axis=1)
    kk = np.full(lk.shape[0], k)
    rest, _ = prestress_rest_lengths(pos, lk, kk, template, prestress)
    return Atom(name=name, positions=pos, masses=np.full(len(pos), mass), links=lk, rest_lengths=rest,
                geometric_lengths=L, stiffness=kk, damping=np.full(lk.shape[0], z), mesh=mesh,
                anchors=anchors, prestress=prestress)
