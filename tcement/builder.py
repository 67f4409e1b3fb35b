"""SceneBuilder: collects masses and links as numpy arrays; never touches Taichi.

``finalize`` turns the collected scene into a :class:`tcement.simulation.Simulation` (a static
:class:`~tcement.model.Model`, a per-step :class:`~tcement.model.State` and a
:class:`~tcement.solver.Solver`). Units are SI: m, kg, s, N/m, N*s/m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import links as L


@dataclass
class LinkTable:
    """All links of a scene as flat float64/int64 arrays (one row per link)."""

    pairs: np.ndarray  # (l, 2) int64
    type: np.ndarray  # (l,) int32, codes from tcement.links
    rest: np.ndarray  # (l,) m: rest length d0 (buffer: threshold de0)
    k: np.ndarray  # (l,) N/m
    z: np.ndarray  # (l,) N*s/m
    kc: np.ndarray  # (l,) N/m, cement compression stiffness (0 for other types)
    kr: np.ndarray  # (l,) N/m, cement zone-3 repulsion slope
    dpeak: np.ndarray  # (l,) m, cement
    dbreak: np.ndarray  # (l,) m, cement
    dfree: np.ndarray  # (l,) m, cement
    level: np.ndarray  # (l,) int32: cement level (0 = inside an atom / not cement)

    @property
    def count(self) -> int:
        return int(self.pairs.shape[0])


def _empty_table() -> dict:
    return {k: [] for k in LinkTable.__dataclass_fields__}


def _as_vec3(value, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a 3-vector of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return arr


def _broadcast(value, n: int, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{what} must be a scalar or an array of length {n}, got shape {arr.shape}")
    return arr.copy()


class SceneBuilder:
    """Collects masses (position, mass, velocity, fixed flag, atom id) and links.

    gravity: m/s^2 vector. medium_damping: N*s/m, a viscous drag from every mobile mass to the
    fixed frame (the paper's low-viscosity medium).
    """

    def __init__(self, gravity=(0.0, 0.0, -9.81), medium_damping: float = 0.0):
        self.gravity = _as_vec3(gravity, "gravity")
        md = float(medium_damping)
        if not np.isfinite(md) or md < 0:
            raise ValueError(f"medium_damping must be finite and >= 0 (N*s/m), got {medium_damping!r}")
        self.medium_damping = md
        self._pos: list[np.ndarray] = []
        self._vel: list[np.ndarray] = []
        self._mass: list[np.ndarray] = []
        self._fixed: list[np.ndarray] = []
        self._atom: list[np.ndarray] = []
        self._n = 0
        self._links = _empty_table()
        self._nl = 0
        self._next_atom = 0
        # Scene parts added by the environment/contacts modules (None when absent).
        self.ground = None
        self.collisions = None
        self.fastened: list[np.ndarray] = []
        self.hidden_masses: list[np.ndarray] = []
        self.atom_names: dict[int, str] = {}

    # ------------------------------------------------------------------ masses
    @property
    def mass_count(self) -> int:
        return self._n

    @property
    def link_count(self) -> int:
        return self._nl

    def new_atom_id(self, name: str = "") -> int:
        """Reserve a fresh atom id (masses of one atom never collide with each other)."""
        a = self._next_atom
        self._next_atom += 1
        if name:
            self.atom_names[a] = name
        return a

    def add_mass(self, position, mass: float, velocity=(0.0, 0.0, 0.0), fixed: bool = False,
                 atom: int | None = None) -> int:
        """Add one mass (kg) at ``position`` (m) with initial ``velocity`` (m/s). Returns its index.

        ``atom``: the atom id it belongs to; by default each mass is an atom of its own.
        """
        ids = self.add_masses(
            _as_vec3(position, "position")[None, :],
            np.array([mass], dtype=np.float64) if np.ndim(mass) == 0 else mass,
            fixed=np.array([bool(fixed)]),
            velocities=_as_vec3(velocity, "velocity")[None, :],
            atom=atom,
        )
        return int(ids[0])

    def add_masses(self, positions, masses, fixed=None, velocities=None, atom=None) -> np.ndarray:
        """Add many masses at once. positions (n,3) m, masses (n,) or scalar kg, fixed (n,) bool,
        velocities (n,3) m/s, atom: None (one atom per mass), an int (all in that atom) or (n,) ints.
        Returns the int64 index array of the new masses."""
        try:
            pos = np.asarray(positions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("positions must be an (n, 3) array of numbers") from None
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise ValueError(f"positions must have shape (n, 3), got {pos.shape}")
        n = pos.shape[0]
        if not np.all(np.isfinite(pos)):
            bad = int(np.argwhere(~np.isfinite(pos))[0, 0])
            raise ValueError(f"position of mass {self._n + bad} is not finite: {pos[bad].tolist()}")
        m = _broadcast(masses, n, "masses")
        if not np.all(np.isfinite(m)) or np.any(m <= 0):
            bad = int(np.argwhere(~(np.isfinite(m) & (m > 0)))[0, 0])
            raise ValueError(f"mass {self._n + bad} must be finite and > 0 kg, got {m[bad]!r}")
        fx = np.zeros(n, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool).reshape(-1)
        if fx.shape != (n,):
            raise ValueError(f"fixed must have length {n}, got {fx.shape}")
        if velocities is None:
            vel = np.zeros((n, 3))
        else:
            vel = np.asarray(velocities, dtype=np.float64)
            if vel.shape != (n, 3):
                raise ValueError(f"velocities must have shape ({n}, 3), got {vel.shape}")
            if not np.all(np.isfinite(vel)):
                raise ValueError("velocities must be finite")
        vel = np.where(fx[:, None], 0.0, vel)
        if atom is None:
            at = np.arange(self._next_atom, self._next_atom + n, dtype=np.int64)
            self._next_atom += n
        else:
            at = np.asarray(atom, dtype=np.int64)
            at = np.full(n, int(at)) if at.ndim == 0 else at.reshape(-1)
            if at.shape != (n,) or np.any(at < 0):
                raise ValueError("atom must be a non-negative id or an array of ids, one per mass")
            self._next_atom = max(self._next_atom, int(at.max()) + 1 if n else 0)
        ids = np.arange(self._n, self._n + n, dtype=np.int64)
        self._pos.append(pos.copy())
        self._vel.append(vel)
        self._mass.append(m)
        self._fixed.append(fx.copy())
        self._atom.append(at)
        self._n += n
        return ids

    # ------------------------------------------------------------------ views
    def positions(self) -> np.ndarray:
        return np.concatenate(self._pos) if self._pos else np.zeros((0, 3))

    def velocities(self) -> np.ndarray:
        return np.concatenate(self._vel) if self._vel else np.zeros((0, 3))

    def masses(self) -> np.ndarray:
        return np.concatenate(self._mass) if self._mass else np.zeros(0)

    def fixed(self) -> np.ndarray:
        return np.concatenate(self._fixed) if self._fixed else np.zeros(0, dtype=bool)

    def atom_ids(self) -> np.ndarray:
        return np.concatenate(self._atom) if self._atom else np.zeros(0, dtype=np.int64)

    def set_positions(self, ids, positions) -> None:
        """Move existing masses (before finalize), e.g. after a settling run."""
        pos = self.positions()
        pos[np.asarray(ids)] = np.asarray(positions, dtype=np.float64)
        self._pos = [pos]

    def link_table(self) -> LinkTable:
        t = self._links
        if not t["pairs"]:
            z = np.zeros(0)
            return LinkTable(np.zeros((0, 2), np.int64), np.zeros(0, np.int32), z, z, z, z, z, z, z, z,
                             np.zeros(0, np.int32))
        return LinkTable(**{k: np.concatenate(v) for k, v in t.items()})

    # ------------------------------------------------------------------ links
    def add_link(self, i: int, j: int, params: L.LinkParams, rest_length: float | None = None,
                 level: int = 0) -> int:
        """Add one link between masses ``i`` and ``j``. Returns the link index.

        rest_length (m): default the current distance (buffers use their ``threshold``)."""
        rl = None if rest_length is None else np.array([rest_length], dtype=np.float64)
        return int(self.add_links(np.array([[i, j]]), params, rest_lengths=rl, level=level)[0])

    def add_links(self, pairs, params: L.LinkParams, rest_lengths=None, level: int = 0) -> np.ndarray:
        """Add many links of one type. pairs (l, 2) mass indices; parameters in ``params`` may be
        per-link arrays of length l; rest_lengths (l,) m, default: current distances.
        Returns the int64 link indices."""
        if not isinstance(params, L.LinkParams):
            raise ValueError(f"params must be a link type such as tc.ViscoElastic(...), got {params!r}")
        try:
            pr = np.asarray(pairs, dtype=np.int64)
        except (TypeError, ValueError):
            raise ValueError("pairs must be an (l, 2) array of mass indices") from None
        if pr.ndim != 2 or pr.shape[1] != 2:
            raise ValueError(f"pairs must have shape (l, 2), got {pr.shape}")
        nl = pr.shape[0]
        if nl and (pr.min() < 0 or pr.max() >= self._n):
            bad = pr[(pr < 0).any(1) | (pr >= self._n).any(1)][0]
            raise ValueError(
                f"link ({int(bad[0])}, {int(bad[1])}) refers to a missing mass (the scene has {self._n} masses)"
            )
        if nl and np.any(pr[:, 0] == pr[:, 1]):
            bad = int(pr[pr[:, 0] == pr[:, 1]][0, 0])
            raise ValueError(f"link from mass {bad} to itself")
        pos = self.positions()
        dist = np.linalg.norm(pos[pr[:, 0]] - pos[pr[:, 1]], axis=1) if nl else np.zeros(0)
        code = params.type_code
        zero = np.zeros(nl)
        k = _broadcast(params.stiffness, nl, "stiffness")
        z = _broadcast(getattr(params, "damping", 0.0), nl, "damping")
        kc = kr = dpeak = dbreak = dfree = zero
        if code in (L.BUFFER, L.VISCO_ELASTIC_BUFFER):
            if rest_lengths is not None:
                raise ValueError("buffer links take their rest length from 'threshold', not rest_lengths")
            rest = _broadcast(params.threshold, nl, "threshold")
        else:
            if rest_lengths is None:
                rest = dist
            else:
                rest = _broadcast(rest_lengths, nl, "rest_lengths")
            if nl and (not np.all(np.isfinite(rest)) or np.any(rest <= 0)):
                bad = int(np.argwhere(~(np.isfinite(rest) & (rest > 0)))[0, 0])
                raise ValueError(
                    f"link ({int(pr[bad, 0])}, {int(pr[bad, 1])}) has rest length {rest[bad]!r} m: "
                    "it must be > 0 (the two masses coincide; give rest_lengths explicitly)"
                )
        if code == L.CEMENT:
            kc = _broadcast(params.kc, nl, "compression_stiffness")
            kr = _broadcast(params.kr, nl, "repulsion_stiffness")
            dpeak = rest * _broadcast(params.peak_ratio, nl, "peak_ratio")
            dbreak = rest * _broadcast(params.break_ratio, nl, "break_ratio")
            dfree = rest * _broadcast(params.free_ratio, nl, "free_ratio")
        t = self._links
        t["pairs"].append(pr.copy())
        t["type"].append(np.full(nl, code, dtype=np.int32))
        t["rest"].append(rest)
        t["k"].append(k)
        t["z"].append(z)
        t["kc"].append(np.asarray(kc, dtype=np.float64))
        t["kr"].append(np.asarray(kr, dtype=np.float64))
        t["dpeak"].append(np.asarray(dpeak, dtype=np.float64))
        t["dbreak"].append(np.asarray(dbreak, dtype=np.float64))
        t["dfree"].append(np.asarray(dfree, dtype=np.float64))
        t["level"].append(np.full(nl, int(level), dtype=np.int32))
        ids = np.arange(self._nl, self._nl + nl, dtype=np.int64)
        self._nl += nl
        return ids

    # ------------------------------------------------------------------ finalize
    def finalize(self, dt: float, precision: str = "f32", arch: str = "cpu", threads: int | None = None,
                 substeps: int = 8, check_stability: bool = True):
        """Build the Taichi model/state/solver and return a :class:`tcement.Simulation`.

        dt: time step T (s). precision: "f32" or "f64". arch: "cpu", "vulkan" or "cuda".
        threads: CPU threads (default: all). substeps: steps fused into one kernel launch.
        Refuses a time step above the stability bound (see :mod:`tcement.stability`).
        """
        from .simulation import Simulation

        return Simulation.from_builder(self, dt=dt, precision=precision, arch=arch, threads=threads,
                                       substeps=substeps, check_stability=check_stability)
