"""SceneBuilder: collects masses and links as numpy arrays; never touches Taichi.

``finalize`` turns the collected scene into a :class:`tcement.simulation.Simulation` (a static
:class:`~tcement.model.Model`, a per-step :class:`~tcement.model.State` and a
:class:`~tcement.solver.Solver`). Units are SI: m, kg, s, N/m, N*s/m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import links as L
from .links import ViscoElastic as ViscoElasticLink
from .transforms import as_vec3, rotation_matrix


def link_capacity(links: int) -> int:
    """The rows kept for ``links`` links: rounded up to 1/16 of the power of two below (at
    least 64), so nearby counts (the cement of two sweep cells) get the same fields."""
    links = max(int(links), 1)
    step = max(64, (1 << (links.bit_length() - 1)) // 16)
    return -(-links // step) * step


@dataclass(frozen=True)
class LinkReserve:
    """Room for links to come (:meth:`SceneBuilder.reserve_links`): ``capacity`` links in all,
    the link type codes to compile in, and whether they are damped or tire (fatigue)."""

    capacity: int
    types: tuple
    damped: bool
    fatigue: bool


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
    fat_m: np.ndarray  # (l,) cement fatigue exponent m (0: no fatigue)
    fat_e: np.ndarray  # (l,) cement fatigue endurance e (load fraction)
    fat_h: np.ndarray  # (l,) cement fatigue counting hysteresis h (load fraction)

    #: Columns that do not change how a scene steps (left out of Simulation.fingerprint).
    NOT_IN_DYNAMICS = ("level",)

    @classmethod
    def dynamic_columns(cls) -> tuple:
        """The names of the columns the dynamics depend on, in table order: every column but
        those of :attr:`NOT_IN_DYNAMICS` (``Simulation.fingerprint`` hashes these)."""
        return tuple(c for c in cls.__dataclass_fields__ if c not in cls.NOT_IN_DYNAMICS)

    @property
    def has_fatigue(self) -> bool:
        return bool(self.count and np.any(self.fat_m > 0))

    @property
    def count(self) -> int:
        return int(self.pairs.shape[0])

    @classmethod
    def empty(cls) -> "LinkTable":
        """A table without links: every column of length 0 with its dtype (float64 unless
        :data:`LINK_COLUMN_DTYPES` says otherwise)."""
        return cls(**{name: np.zeros((0, 2) if name == "pairs" else 0, LINK_COLUMN_DTYPES.get(name, np.float64))
                      for name in cls.__dataclass_fields__})


#: dtypes of the LinkTable columns that are not float64.
LINK_COLUMN_DTYPES = {"pairs": np.int64, "type": np.int32, "level": np.int32}



def _empty_table() -> dict:
    return {k: [] for k in LinkTable.__dataclass_fields__}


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
        self.gravity = as_vec3(gravity, "gravity")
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
        self.fastened: list[tuple] = []  # (mass ids, stiffness or None, damping)
        self.hidden_masses: list[np.ndarray] = []
        self.atom_names: dict[int, str] = {}
        self.environment_atoms: set[int] = set()  # ground, pendulum: not part of any fragment
        self._component: dict[int, int] = {}  # atom id -> component id (recursive construction)
        self._radius: dict[int, float] = {}  # mass id -> contact radius (m), overrides the default
        self.pendulum = None  # (pivot, bob) mass ids
        self.drives: list[tuple] = []  # (mass ids, motion), in the order given
        self.shaker = None  # the ground's motion (tc.Sinusoid, ...), or None
        self._drive_origin: dict[int, np.ndarray] = {}  # mass id -> X0 (m) its motion starts from
        #: Room kept for links set on the running simulation (:meth:`reserve_links`), or None.
        self.link_reserve: LinkReserve | None = None
        #: The contact grid's box (origin, cells per axis, cell size) of the simulation running
        #: this scene, kept while it holds the positions (``Simulation.cement`` sets it), or None.
        self.contact_grid_box = None

    def copy(self) -> "SceneBuilder":
        """An independent copy of everything collected so far (masses, links, atoms, environment)."""
        import copy

        return copy.deepcopy(self)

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
            as_vec3(position, "position")[None, :],
            np.array([mass], dtype=np.float64) if np.ndim(mass) == 0 else mass,
            fixed=np.array([bool(fixed)]),
            velocities=as_vec3(velocity, "velocity")[None, :],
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

    # ------------------------------------------------------------------ atoms
    def add_atom(self, atom, position=(0.0, 0.0, 0.0), rotation=None, velocity=(0.0, 0.0, 0.0),
                 fixed=False) -> int:
        """Place an :class:`tcement.atoms.Atom`: its local coordinates are rotated (3x3 matrix,
        or a rotation vector axis*angle in rad), then ``position`` (m) is added. ``velocity`` m/s
        for every mass; ``fixed`` True fixes the whole atom (e.g. an invisible ceiling block).
        Returns the new atom id."""
        R = rotation_matrix(rotation)
        v = as_vec3(velocity, "velocity")
        vel = np.repeat(v[None, :], atom.n_masses, axis=0)
        fx = np.full(atom.n_masses, bool(fixed))
        ids, _ = atom.add_to(self, rotation=R, position=as_vec3(position, "position"), fixed=fx,
                             velocities=vel)
        return int(self.atom_ids()[ids[0]])

    def add_mesh(self, mesh, atom, position=(0, 0, 0), rotation=None, scale=1.0, fill="solid", thickness=None,
                 density=None, fixed=False) -> np.ndarray:
        """Fill a closed triangle mesh (a file path: OBJ, STL, PLY, glTF/GLB; or a trimesh.Trimesh)
        with copies of ``atom`` on its own stacking lattice, then rotate it (3x3 matrix or rotation
        vector, rad) about the mesh's origin and move it by ``position`` (m). ``scale``: mesh units
        to m (a factor or 3). ``fill``: "solid" (cell centre inside the mesh) or "shell" (inside and
        within ``thickness`` m of the surface). ``density`` kg/m^3 sets the masses from each atom's
        cell volume (None: the atom's own masses). ``fixed``: hold every mass. Returns the new atom
        ids (int64 array), to cement like any others. See :mod:`tcement.mesh`."""
        from .mesh import add_mesh

        return add_mesh(self, mesh, atom, position=position, rotation=rotation, scale=scale, fill=fill,
                        thickness=thickness, density=density, fixed=fixed)

    def atom_masses(self, atom_id: int) -> np.ndarray:
        """Mass indices of one atom."""
        return np.nonzero(self.atom_ids() == int(atom_id))[0]

    def atoms(self) -> np.ndarray:
        """Sorted ids of all atoms that hold masses."""
        return np.unique(self.atom_ids())

    def component_ids(self) -> np.ndarray:
        """Component id per mass (recursive construction); by default the atom id."""
        at = self.atom_ids()
        if not self._component:
            return at.copy()
        lut = np.arange(self._next_atom)
        for a, c in self._component.items():
            lut[a] = c
        return lut[at]

    def set_component(self, atom_ids, component: int) -> None:
        """Group atoms into one component (a cemented assembly used as a building block)."""
        for a in np.asarray(atom_ids, dtype=np.int64).reshape(-1):
            self._component[int(a)] = int(component)

    def add_assembly(self, other: "SceneBuilder", position=(0.0, 0.0, 0.0), rotation=None,
                     velocity=(0.0, 0.0, 0.0)) -> list[int]:
        """Copy another builder's masses and links (its atoms and inner cement) into this one,
        rotated then translated, as one component. Returns the new atom ids (a list); cement
        between components is added later with ``cement(..., between="components")``."""
        R = rotation_matrix(rotation)
        pos = other.positions() @ R.T + as_vec3(position, "position")
        vel = other.velocities() @ R.T + as_vec3(velocity, "velocity")
        old_atoms = other.atom_ids()
        uniq = np.unique(old_atoms)
        remap = {int(a): self.new_atom_id(other.atom_names.get(int(a), "")) for a in uniq}
        new_atoms = np.array([remap[int(a)] for a in old_atoms], dtype=np.int64)
        base = self._n
        self.add_masses(pos, other.masses(), fixed=other.fixed(), velocities=vel, atom=new_atoms)
        t = other.link_table()
        if t.count:
            for key in self._links:
                arr = getattr(t, key)
                self._links[key].append(arr + base if key == "pairs" else arr.copy())
            self._nl += t.count
        comp = min(remap.values())
        self.set_component(list(remap.values()), comp)
        return sorted(remap.values())

    def cement(self, params, contact_distance: float, atoms=None, atom_pairs=None, regions=(),
               level: int = 1, between: str = "atoms") -> np.ndarray:
        """The instantaneous cement set at the builder's positions: a cement link (rest length =
        current distance) between every pair of masses of different atoms within
        ``contact_distance`` (m). ``atoms``: only these atoms; ``atom_pairs``: only these pairs
        of atoms; ``regions``: list of (tc.Region, tc.Cement) overrides to weaken or reinforce;
        ``level``: recorded on each link (inner 1, outer 2, ...); ``between="components"`` cements
        across components only (recursive construction). Returns the new link ids."""
        from .cement import add_cement

        return add_cement(self, params, contact_distance, atoms=atoms, atom_pairs=atom_pairs,
                          regions=regions, level=level, between=between)

    # ------------------------------------------------------------------ environment
    def set_radius(self, ids, radius: float) -> None:
        """Contact radius (m) of chosen masses (default: the collisions' radius)."""
        r = float(radius)
        if not np.isfinite(r) or r <= 0:
            raise ValueError(f"radius must be finite and > 0 m, got {radius!r}")
        for i in np.asarray(ids, dtype=np.int64).reshape(-1):
            if not 0 <= i < self._n:
                raise ValueError(f"set_radius: mass {int(i)} does not exist")
            self._radius[int(i)] = r

    def radii(self, default: float) -> np.ndarray:
        """Contact radius per mass (m)."""
        r = np.full(self._n, float(default))
        for i, v in self._radius.items():
            r[i] = v
        return r

    def add_ground(self, height: float = 0.0, stiffness: float = 1e4, damping: float = 1.0,
                   friction=None, radius: float | None = None) -> int:
        """The ground: one fixed mass underneath, acting on every mobile mass through a
        visco-elastic bumper on its height (N/m, N*s/m; active while the mass is below
        ``height + radius``) and, with ``friction=tc.DryFriction(...)``, dry friction.
        ``radius`` (m): default each mass's contact radius (0 without collisions).
        Returns the ground mass index."""
        from .environment import Ground

        if self.ground is not None:
            raise ValueError("the scene already has a ground")
        g = Ground(height=height, stiffness=stiffness, damping=damping, friction=friction, radius=radius)
        pos = self.positions()
        cx, cy = (pos[:, :2].mean(0) if len(pos) else np.zeros(2))
        aid = self.new_atom_id("ground")
        self.environment_atoms.add(aid)
        gid = self.add_mass((cx, cy, float(height) - 1.0), mass=1.0, fixed=True, atom=aid)
        self.hidden_masses.append(np.array([gid]))
        g.mass_id = gid
        self.ground = g
        return gid

    def _mass_ids(self, mass_ids, what: str) -> np.ndarray:
        ids = np.asarray(mass_ids, dtype=np.int64).reshape(-1)
        if ids.size and (ids.min() < 0 or ids.max() >= self._n):
            raise ValueError(f"{what}: mass ids must be in 0..{self._n - 1}")
        return ids

    def _hold(self, ids) -> None:
        """Make masses fixed, at rest."""
        fx = self.fixed()
        fx[ids] = True
        self._fixed = [fx]
        vel = self.velocities()
        vel[ids] = 0.0
        self._vel = [vel]

    def fasten(self, mass_ids, stiffness: float | None = None, damping: float = 0.0) -> None:
        """Fasten masses to the ground (foundations). ``stiffness=None``: held fixed; else a
        visco-elastic link (N/m, N*s/m) from each mass to its current position on the ground."""
        ids = self._mass_ids(mass_ids, "fasten")
        if stiffness is None:
            self._hold(ids)
        else:
            k = float(stiffness)
            z = float(damping)
            if not (np.isfinite(k) and k > 0 and np.isfinite(z) and z >= 0):
                raise ValueError(f"fasten: stiffness must be > 0 and damping >= 0, got {stiffness!r}, {damping!r}")
        self.fastened.append((ids, stiffness, damping))

    def drive(self, mass_ids, motion) -> None:
        """Make masses follow a prescribed motion (``tc.Sinusoid(...)``, ``tc.Samples(...)``):
        mass i is at ``X0_i + motion.displacement(t)`` at every step, ``X0_i`` the position
        where it is now. Driven masses are fixed masses that the step kernel moves (no host work
        per step): nothing pushes them back, and their links and contacts act on the others.
        A mass may be driven once."""
        from .motion import as_motion

        motion = as_motion(motion)
        ids = np.unique(self._mass_ids(mass_ids, "drive"))
        taken = set().union(*(set(i.tolist()) for i, _ in self.drives)) if self.drives else set()
        again = sorted(taken & set(ids.tolist()))
        if again:
            raise ValueError(f"drive: mass {again[0]} is already driven")
        self._hold(ids)
        pos = self.positions()
        for i in ids.tolist():
            self._drive_origin.setdefault(int(i), pos[i].copy())
        self.drives.append((ids, motion))

    def shake(self, motion) -> None:
        """A shaking table: the ground (its plane and its mass) and every fastened foundation
        follow ``motion`` together (held foundations are driven by it, the foundation springs'
        ends move with it); the ground's bumper and dry friction act on the velocity relative
        to the moving ground. Masses given to :meth:`drive` keep their own motion."""
        from .motion import as_motion

        self.shaker = as_motion(motion, "the shaker's motion")

    def drive_table(self):
        """(motions, per-mass motion index (-1: not driven), per-mass origin X0 (m)) of the
        driven masses: those of :meth:`drive`, and with :meth:`shake` the ground mass and the
        held foundations. The shaker, when there is one, is the last motion."""
        n = self._n
        index = np.full(n, -1, np.int64)
        motions = []
        for ids, m in self.drives:
            motions.append(m)
            index[ids] = len(motions) - 1
        if self.shaker is not None:
            motions.append(self.shaker)
            k = len(motions) - 1
            held = [ids for ids, stiff, _ in self.fastened if stiff is None]
            if self.ground is not None:
                held.append(np.array([self.ground.mass_id]))
            for ids in held:
                ids = np.asarray(ids, np.int64)
                free = ids[index[ids] < 0]
                index[free] = k
        pos = self.positions()
        origin = pos.copy()
        for i in np.nonzero(index >= 0)[0].tolist():
            origin[i] = self._drive_origin.setdefault(int(i), pos[i].copy())
        return motions, index, origin

    def add_pendulum(self, pivot, bob_mass: float, length: float, angle: float, plane="xz",
                     rod_stiffness: float | None = None, rod_damping: float = 0.0,
                     bob_radius: float | None = None) -> int:
        """The destroyer: a fixed pivot, a heavy bob (kg) at ``length`` (m) below it, turned by
        ``angle`` (rad) in the vertical ``plane`` ("xz", "yz", or a horizontal 3-vector giving
        the swing direction; positive angles lift the bob towards -direction so that it swings
        towards +direction), held by a stiff visco-elastic rod. Returns the bob's mass index."""
        piv = as_vec3(pivot, "pivot")
        m = float(bob_mass)
        Lr = float(length)
        if not (np.isfinite(m) and m > 0):
            raise ValueError(f"bob_mass must be > 0 kg, got {bob_mass!r}")
        if not (np.isfinite(Lr) and Lr > 0):
            raise ValueError(f"length must be > 0 m, got {length!r}")
        a = float(angle)
        if not np.isfinite(a) or abs(a) >= np.pi:
            raise ValueError(f"angle must be in (-pi, pi) rad, got {angle!r}")
        if isinstance(plane, str):
            if plane not in ("xz", "yz"):
                raise ValueError(f"plane must be 'xz', 'yz' or a horizontal vector, got {plane!r}")
            e = np.array([1.0, 0.0, 0.0]) if plane == "xz" else np.array([0.0, 1.0, 0.0])
        else:
            e = as_vec3(plane, "plane")
            e[2] = 0.0
            if np.linalg.norm(e) == 0:
                raise ValueError("plane vector must have a horizontal component")
            e = e / np.linalg.norm(e)
        up = np.array([0.0, 0.0, 1.0])
        bob_pos = piv + Lr * (-np.sin(a) * e - np.cos(a) * up)
        aid = self.new_atom_id("pendulum")
        self.environment_atoms.add(aid)
        p = self.add_mass(piv, mass=1.0, fixed=True, atom=aid)
        bid = self.new_atom_id("pendulum bob")
        self.environment_atoms.add(bid)
        bob = self.add_mass(bob_pos, mass=m, atom=bid)
        g = float(np.linalg.norm(self.gravity)) or 9.81
        # Rod: stretch under the bob's weight at the bottom of a full swing (<= 5 m g) kept ~1e-4 L.
        k = 5.0 * m * g / (1e-4 * Lr) if rod_stiffness is None else float(rod_stiffness)
        self.add_link(p, bob, ViscoElasticLink(stiffness=k, damping=rod_damping))
        if bob_radius is not None:
            self.set_radius([bob], bob_radius)
        self.pendulum = (p, bob)
        return bob

    def enable_collisions(self, params, radius: float | None = None, skin: float | None = None,
                          cell_capacity: int = 32, broad_phase: str = "grid") -> None:
        """Contacts between all masses of different atoms through a visco-elastic buffer.
        Two masses touch when closer than the sum of their contact radii; ``radius`` (m) is the
        default radius (half ``params.threshold`` if None). ``skin`` (m): grid rebuild margin.
        Intact cement pairs are skipped (their cement already repels)."""
        from .environment import Collisions

        if not isinstance(params, (L.ViscoElasticBuffer, L.Buffer)):
            raise ValueError("enable_collisions takes tc.ViscoElasticBuffer(...) or tc.Buffer(...)")
        self.collisions = Collisions(params=params, radius=radius, skin=skin, cell_capacity=cell_capacity,
                                     broad_phase=broad_phase)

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
            return LinkTable.empty()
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
        k = _broadcast(params.stiffness, nl, "stiffness")
        z = _broadcast(getattr(params, "damping", 0.0), nl, "damping")
        if params.rest_from_threshold:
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
        cols = {"pairs": pr.copy(), "type": np.full(nl, code), "rest": rest, "k": k, "z": z,
                "level": np.full(nl, int(level))}
        cols.update(params.table_columns(rest, nl, _broadcast))  # the type's own columns (links.py)
        unknown = set(cols) - set(self._links)
        assert not unknown, f"{type(params).__name__}.table_columns: {sorted(unknown)} are no LinkTable columns"
        for name, column in self._links.items():  # every column, the others 0 for this type
            dtype = LINK_COLUMN_DTYPES.get(name, np.float64)
            column.append(np.asarray(cols[name], dtype=dtype) if name in cols else np.zeros(nl, dtype))
        ids = np.arange(self._nl, self._nl + nl, dtype=np.int64)
        self._nl += nl
        return ids

    def reserve_links(self, count: int, params) -> "LinkReserve":
        """Keep room for ``count`` more links of the type of ``params`` (e.g. the cement that
        :meth:`tcement.Simulation.cement` sets after a settle stage) beyond the links there now.
        ``params``: a link type such as ``tc.Cement(...)``, or a list of them (the cement of
        several regions: every type, and damping or fatigue if any of them has it, is compiled
        in).

        The simulation's fields are then sized for them and its kernels compiled with their
        type, so setting up to that many links later takes the same fields and kernels (nothing
        is compiled again; without a reserve a new set of links means new fields, compiled anew:
        about a second for a paper scene on a 2-core CPU). The room is a number of rows in all,
        fixed now from the links already added: call it after the atoms' own links. It is
        rounded up (see :func:`link_capacity`), so scenes whose link counts differ a little
        share fields. More links than reserved still work: they get new fields. Nothing of the
        physics changes: the room holds no link until one is set. Returns the reserve (also
        ``builder.link_reserve``)."""
        kinds = list(params) if isinstance(params, (list, tuple)) else [params]
        if not kinds or not all(isinstance(p, L.LinkParams) for p in kinds):
            raise ValueError(f"params must be a link type such as tc.Cement(...) or a list of them, got {params!r}")
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
            raise ValueError(f"count must be a whole number of links, got {count!r}")
        count = int(count)
        if count < 0:
            raise ValueError(f"count must be >= 0, got {count}")
        types = tuple(sorted({int(p.type_code) for p in kinds}))
        fatigue = any(getattr(p, "fatigue", None) is not None for p in kinds)
        damped = any(bool(np.any(np.asarray(getattr(p, "damping", 0.0), dtype=np.float64) > 0)) for p in kinds)
        self.link_reserve = LinkReserve(link_capacity(self._nl + count), types, damped, fatigue)
        return self.link_reserve

    def max_stable_dt(self) -> float:
        """The stability bound on the time step (s) for the scene as built so far."""
        from .stability import scene_report

        return scene_report(self).dt_max

    # ------------------------------------------------------------------ finalize
    def finalize(self, dt: float, precision: str = "f32", arch: str = "cpu", threads: int | None = None,
                 steps_per_launch: int | None = None, check_stability: bool = True, execution: str = "auto",
                 anchors: str = "shared", substeps: int | None = None):
        """Build the Taichi model/state/solver and return a :class:`tcement.Simulation`.

        dt: time step T (s). precision: "f32" or "f64". arch: "cpu", "vulkan" or "cuda".
        threads: CPU threads (default: all). steps_per_launch: time steps fused into one launch
        of the parallel kernel (default :data:`tcement.launch.STEPS_PER_LAUNCH`; ``substeps``,
        its old name, still works and warns). execution: "auto" (``threads=1`` runs serial, ``threads>=2``
        parallel, otherwise both are timed on this scene and the faster kept), "serial" or
        "parallel"; ``sim.execution`` says what was chosen and why. Refuses a time step above
        the stability bound (see :mod:`tcement.stability`). anchors: "shared" (one anchor at the
        scene's centre: link vectors are offset differences, free) or "per_mass" (each mass's
        own anchor: link lengths as precise as themselves wherever the masses are, about a
        fifth more time per link-step in f32); see :class:`tcement.model.State`.
        """
        from .launch import steps_per_launch as _spl
        from .simulation import Simulation

        spl = _spl(steps_per_launch, substeps, "SceneBuilder.finalize")
        return Simulation.from_builder(self, dt=dt, precision=precision, arch=arch, threads=threads,
                                       steps_per_launch=spl, check_stability=check_stability,
                                       execution=execution, anchors=anchors)
