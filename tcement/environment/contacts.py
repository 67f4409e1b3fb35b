"""Contacts between atoms: a dense uniform grid and sorted Verlet neighbour lists, kept and
rebuilt on the device inside the step kernels.

Masses of different atoms closer than the sum of their radii repel through a visco-elastic
buffer. Each mass gathers its contacts from its neighbour list, built from the 27 grid cells
around its own cell and holding every mass of another atom within ``r_i + r_j + skin``, sorted by
index: the sum runs in increasing index order, so it is bit-identical to a brute-force scan.

The list stays exact while no mass has moved more than half the skin since the build. Each step
checks that, mass by mass, on the position it has just computed, and raises a flag; the next
step starts by rebuilding the grid and the lists (in the same kernel launch, no host round trip).
A cell or list overflow stops the launch before any force is computed from the incomplete lists;
the solver then grows the grid and carries on. Masses outside the grid box go to the border cells
(correct, only slower). "Big" masses (radius over 1.5x the default, e.g. the pendulum's bob) stay
out of the grid and are checked against every mass each step. Pairs joined by an intact cement
link are skipped: the cement's own zone 1 repels them.
"""

import numpy as np
import taichi as ti

from .. import fieldtrees
from ..model import field_layout, fill_field

from .contact_pairs import HostContacts
from .contact_slots import (N_FLAGS, N_PARAMS, NEED_REBUILD, NO_CONTACT, OVERFLOW, P_CELL,  # noqa: F401
                            P_DAMPING, P_HALF_SKIN_SQ, P_INV_DT, P_ORIGIN, P_SKIN, P_STIFFNESS, REBUILDS,
                            STEPS_DONE)
from .params import KISSING, MAX_NEIGHBOURS, Collisions  # noqa: F401  (re-exported)



def _field(fb, dtype, n, vec=0):
    f = ti.Vector.field(vec, dtype=dtype) if vec else ti.field(dtype=dtype)
    fb.dense(ti.i, max(int(n), 1)).place(f)
    return f


def collide_mask(builder) -> np.ndarray:
    """Masses that take part in contacts: all but the ground's own mass."""
    m = np.ones(builder.mass_count, bool)
    if builder.ground is not None:
        m[builder.ground.mass_id] = False
    return m


class ContactGrid:
    """Device side of the contacts of one model: grid, neighbour lists, flags and force funcs.
    ``capacity``: entries per grid cell; ``list_capacity``: entries per neighbour list."""

    def __init__(self, builder, model, state, dt, capacity=None, list_capacity=None):
        c = builder.collisions
        n = model.n
        R = model.real
        self.model = model
        self.state = state
        g = ContactGrid.geometry(builder)
        self.nbig = len(g["big"])
        self.dims = g["dims"]
        self.capacity = int(capacity or c.cell_capacity)
        self.list_capacity = max(int(list_capacity or MAX_NEIGHBOURS), MAX_NEIGHBOURS)
        self.ncell = int(np.prod(self.dims))
        self.damped = c.damping > 0
        self.brute = c.broad_phase == "brute"

        fb = ti.FieldsBuilder()
        self.radius = _field(fb, R, n)
        self.collide = _field(fb, ti.i32, n)
        self.is_big = _field(fb, ti.i32, n)
        self.big_list = _field(fb, ti.i32, max(self.nbig, 1))
        self.params = _field(fb, R, N_PARAMS)  # slots P_*
        self.build_pos = _field(fb, R, n, 3)
        self.nbr_list = _field(fb, ti.i32, n * self.list_capacity)
        # per list entry: the cement link joining the pair (-1 none, -2 several: scan them)
        self.nbr_cement = _field(fb, ti.i32, n * self.list_capacity if model.has_cement else 1)
        self.nbr_count = _field(fb, ti.i32, n)
        self.cell_count = _field(fb, ti.i32, self.ncell)
        self.cell_items = _field(fb, ti.i32, self.ncell * self.capacity)
        self.flags = _field(fb, ti.i32, N_FLAGS)
        # per mass: the first step at which a big mass touched another atom (written by its own
        # thread only; atomics there broke the Vulkan build of the step kernel)
        self.first_contact = _field(fb, ti.i32, n)
        self._tree = fb.finalize()
        self._upload = None
        self.host = HostContacts(self)  # the pairs and energy at positions given on the host
        self.refill(builder, dt, fresh=True)

    @staticmethod
    def geometry(builder) -> dict:
        """The grid of a scene (numpy): contact radius and collide mask per mass, the big masses,
        the cell size, the grid's origin and its cells along each axis."""
        c = builder.collisions
        radius = builder.radii(c.radius)
        mask = collide_mask(builder)
        big = mask & (radius > 1.5 * c.radius)
        small = mask & ~big
        pos = builder.positions()
        rmax = float(radius[small].max()) if small.any() else c.radius
        cell = 2.0 * rmax + c.skin
        kept = ContactGrid._kept_box(builder, pos, cell)
        if kept is not None:
            return {"radius": radius, "mask": mask, "big": np.nonzero(big)[0], "cell": kept[2], "origin": kept[0],
                    "dims": kept[1]}
        lo = pos.min(0) - 4 * cell
        hi = pos.max(0) + 4 * cell
        if builder.ground is not None:
            lo[2] = min(lo[2], builder.ground.height - 2 * cell)
        dims = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
        while np.prod(dims) > 4_000_000:
            cell *= 1.25
            dims = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
        return {"radius": radius, "mask": mask, "big": np.nonzero(big)[0], "cell": cell, "origin": lo, "dims": dims}

    @staticmethod
    def _kept_box(builder, pos, cell: float):
        """The grid box of the running simulation (``builder.contact_grid_box``: origin, cells
        along each axis, cell size; set by ``Simulation.cement``) when it still serves these
        positions -- cells at least ``cell`` wide, every mass two cells inside the box, the
        ground's height too -- so the scene rebuilt at run time keeps its grid's shape (and its
        compiled kernels, :mod:`tcement.slots`). The box decides only which lists hold a pair,
        never a force. None otherwise."""
        box = getattr(builder, "contact_grid_box", None)
        if box is None:
            return None
        origin, dims, size = np.asarray(box[0], np.float64), np.asarray(box[1], np.int64), float(box[2])
        if size < cell or not len(pos):
            return None
        lo, hi = origin + 2 * size, origin + (dims - 2) * size
        if builder.ground is not None and builder.ground.height - 2 * size < origin[2]:
            return None
        if not (np.all(pos >= lo) and np.all(pos <= hi)):
            return None
        return origin.copy(), dims.copy(), size

    @staticmethod
    def shape_of(builder, has_cement: bool, capacity=None, list_capacity=None) -> tuple:
        """What the grid's fields and its compiled-in loops depend on: the cells along each axis,
        the cell and list capacities, the number of big masses, damping, broad phase, cement."""
        c = builder.collisions
        g = ContactGrid.geometry(builder)
        return (tuple(int(v) for v in g["dims"]), int(capacity or c.cell_capacity),
                max(int(list_capacity or MAX_NEIGHBOURS), MAX_NEIGHBOURS), len(g["big"]), c.damping > 0,
                c.broad_phase == "brute", bool(has_cement))

    @property
    def shape(self) -> tuple:
        return (tuple(int(v) for v in self.dims), self.capacity, self.list_capacity, self.nbig, self.damped,
                self.brute, bool(self.model.has_cement))

    def refill(self, builder, dt, fresh: bool = False) -> None:
        """This scene's values (of the same :meth:`shape_of`) into the fields, in one kernel, and
        the grid back to a new one's state (lists and cells cleared, unless ``fresh``: new fields
        are zero already)."""
        c = builder.collisions
        g = ContactGrid.geometry(builder)
        if not fresh and ContactGrid.shape_of(builder, self.model.has_cement, self.capacity,
                                              self.list_capacity) != self.shape:
            raise ValueError("refill: the scene's contact grid differs from this one")
        self.builder = builder
        self.params_law = c
        self.radius_np = g["radius"]
        self.collide_np = g["mask"]
        self.big_np = g["big"]
        self.cell, self.origin = g["cell"], g["origin"]
        n = self.model.n
        rt = np.float32 if self.model.precision == "f32" else np.float64
        per_mass_int = np.zeros((max(n, 1), 2), np.int32)
        per_mass_int[:n, 0] = g["mask"]
        per_mass_int[self.big_np, 1] = 1
        big = np.zeros(max(self.nbig, 1), np.int32)
        big[: self.nbig] = self.big_np
        p = np.zeros(N_PARAMS)
        p[P_STIFFNESS], p[P_DAMPING] = c.stiffness, c.damping
        p[P_HALF_SKIN_SQ] = (0.5 * c.skin) ** 2
        p[P_CELL] = g["cell"]
        p[P_ORIGIN : P_ORIGIN + 3] = g["origin"]
        p[P_SKIN] = c.skin
        p[P_INV_DT] = 1.0 / dt
        radius = np.zeros(max(n, 1))
        radius[:n] = g["radius"]
        #: what the contact forces depend on (``Simulation.fingerprint``): each mass's radius and
        #: whether it collides, and the buffer law's stiffness and damping (the grid's cell, origin
        #: and skin decide only which lists hold a pair, never the force)
        self.dynamics_np = (np.asarray(g["radius"], np.float64).copy(), np.asarray(g["mask"]).astype(np.int8),
                            np.array([c.stiffness, c.damping]))
        if self._upload is None:
            self._upload = self._make_upload()
        self._upload(radius.astype(rt), per_mass_int, big, p.astype(rt), 0 if fresh else 1)

    def _make_upload(self):
        n, nbig, ncap, cap, ncell = self.model.n, self.nbig, self.list_capacity, self.capacity, self.ncell
        has_cement = self.model.has_cement
        radius, collide, is_big, big_list, params = self.radius, self.collide, self.is_big, self.big_list, self.params
        build_pos, nbr_list, nbr_cement, nbr_count = self.build_pos, self.nbr_list, self.nbr_cement, self.nbr_count
        cell_count, cell_items, flags, first_contact = self.cell_count, self.cell_items, self.flags, self.first_contact
        rows = max(n * ncap, ncell * cap, n, N_PARAMS)

        @ti.kernel
        def upload(rad: ti.types.ndarray(), mi: ti.types.ndarray(), big: ti.types.ndarray(), p: ti.types.ndarray(),
                   clear: ti.i32):
            for r in range(rows):  # one loop (one task to compile) over the longest of the tables
                if r < n:
                    radius[r] = rad[r]
                    collide[r] = mi[r, 0]
                    is_big[r] = mi[r, 1]
                    first_contact[r] = NO_CONTACT
                    if clear != 0:
                        build_pos[r] = ti.Vector([0.0, 0.0, 0.0])
                        nbr_count[r] = 0
                if r < nbig:
                    big_list[r] = big[r]
                if r < N_PARAMS:
                    params[r] = p[r]
                if r < N_FLAGS:
                    flags[r] = 1 if r == NEED_REBUILD else 0
                if clear != 0:
                    if r < n * ncap:
                        nbr_list[r] = 0
                        if ti.static(has_cement):
                            nbr_cement[r] = 0
                    if r < ncell:
                        cell_count[r] = 0
                    if r < ncell * cap:
                        cell_items[r] = 0

        return upload

    #: The per-step fields of the grid that a snapshot carries (``Simulation.get_state``).
    STATE_FIELDS = ("build_pos", "nbr_list", "nbr_cement", "nbr_count", "cell_count", "cell_items", "flags",
                    "first_contact")

    def snapshot(self) -> dict:
        """:attr:`STATE_FIELDS` as numpy arrays of the fields' shapes, read by one kernel."""
        return self._read_back(self.STATE_FIELDS)

    #: The fields of :attr:`STATE_FIELDS` that :meth:`lists` reads back.
    LIST_FIELDS = ("build_pos", "nbr_list", "nbr_count", "flags")

    def _read_back(self, names: tuple) -> dict:
        """The fields ``names`` (all of :attr:`STATE_FIELDS`, or :attr:`LIST_FIELDS`) as numpy
        arrays of their shapes, in one launch of one kernel compiled once for both uses (the
        fields not read get one-element stand-ins)."""
        if getattr(self, "_download", None) is None:
            self._download = self._make_download()
        arrays = {}
        for name in self.STATE_FIELDS:
            shape, dtype = field_layout(getattr(self, name))
            arrays[name] = np.zeros(shape if name in names else (1,) * len(shape), dtype)
        rows = max(getattr(self, name).shape[0] for name in names)
        everything = all(name in names for name in self.STATE_FIELDS)
        self._download(*(arrays[name] for name in self.STATE_FIELDS), rows, 1 if everything else 0)
        return {name: arrays[name] for name in names}

    def _make_download(self):
        f = {name: getattr(self, name) for name in self.STATE_FIELDS}
        size = {name: fld.shape[0] for name, fld in f.items()}
        bp, nl, nc, cnt, cc, ci, fl, fc = (f[k] for k in self.STATE_FIELDS)
        s_bp, s_nl, s_nc, s_cnt, s_cc, s_ci, s_fl, s_fc = (size[k] for k in self.STATE_FIELDS)

        @ti.kernel
        def download(build_pos: ti.types.ndarray(), nbr_list: ti.types.ndarray(), nbr_cement: ti.types.ndarray(),
                     nbr_count: ti.types.ndarray(), cell_count: ti.types.ndarray(), cell_items: ti.types.ndarray(),
                     flags: ti.types.ndarray(), first_contact: ti.types.ndarray(), nrows: ti.i32, everything: ti.i32):
            for r in range(nrows):  # one loop over the longest field read
                if r < s_bp:
                    for c in ti.static(range(3)):
                        build_pos[r, c] = bp[r][c]
                if r < s_nl:
                    nbr_list[r] = nl[r]
                if r < s_cnt:
                    nbr_count[r] = cnt[r]
                if r < s_fl:
                    flags[r] = fl[r]
                if everything != 0:
                    if r < s_nc:
                        nbr_cement[r] = nc[r]
                    if r < s_cc:
                        cell_count[r] = cc[r]
                    if r < s_ci:
                        cell_items[r] = ci[r]
                    if r < s_fc:
                        first_contact[r] = fc[r]

        return download

    # ------------------------------------------------------------------ host side
    def request_rebuild(self) -> None:
        """Make the next step rebuild the grid and lists (after positions were set from the host)."""
        self.flags[NEED_REBUILD] = 1

    def reset(self) -> None:
        """Back to the state of a new grid: no rebuild counted yet, one due."""
        fill_field(self.flags, np.array([0, 1, 0, 0], np.int32), N_FLAGS)
        fill_field(self.first_contact, np.full(self.model.n, NO_CONTACT, np.int32), self.model.n)

    def first_big_contact_step(self):
        """The first step at which a big mass (radius over 1.5x the default: the bob) touched a
        mass of another atom, or None."""
        if not self.nbig:
            return None
        v = int(self.first_contact.to_numpy()[self.big_np].min())
        return None if v == NO_CONTACT else v

    @property
    def rebuilds(self) -> int:
        """Grid and neighbour-list rebuilds so far."""
        return int(self.flags[REBUILDS])

    def destroy(self):
        if self._tree is not None:
            fieldtrees.release(self._tree, fieldtrees.nbytes_of(self))
            self._tree = None

    # ------------------------------------------------------------------ device side
    def make_funcs(self, serial_rebuild: bool):
        """Taichi funcs ``(rebuild, force, check_moved)`` for the solver's kernels (see
        :func:`tcement.environment.contact_funcs.make`)."""
        from .contact_funcs import make

        return make(self, serial_rebuild)

    # ------------------------------------------------------------------ host side (numpy)
    # the contact pairs and energy at positions given on the host: tcement.environment.contact_pairs
    def pairs_numpy(self, x) -> np.ndarray:
        """Contact pairs (i<j) at ``x``: different atoms, closer than r_i + r_j, both colliding,
        not joined by an intact cement link; sorted by (i, j). For tests and energy."""
        return self.host.pairs(x)

    def pairs_numpy_both(self, x, xp) -> tuple:
        """:meth:`pairs_numpy` at ``x`` and at ``xp`` (the previous positions), from one set of
        candidates (the same pairs, in the same order, as two calls)."""
        return self.host.pairs_both(x, xp)

    def energy(self, x) -> float:
        """Elastic energy (J) of the contacts at ``x``."""
        return self.host.energy(x)

    def energy_both(self, x, xp) -> tuple:
        """:meth:`energy` at ``x`` and at ``xp`` (the previous positions), from one set of candidates."""
        return self.host.energy_both(x, xp)

    def lists(self):
        """The device's neighbour lists as they stand: (build positions (n, 3) float64 m, the
        lists (n, list_capacity) int32, their lengths (n,) int32), read back by the snapshot's
        kernel (the lists' fields only); None while they are not current (a rebuild pending, or an
        overflow)."""
        n, ncap = self.model.n, self.list_capacity
        arrays = self._read_back(self.LIST_FIELDS)
        flags = arrays["flags"]
        if flags[NEED_REBUILD] != 0 or flags[OVERFLOW] != 0:
            return None
        return (arrays["build_pos"][:n].astype(np.float64), arrays["nbr_list"][: n * ncap].reshape(n, ncap),
                arrays["nbr_count"][:n])
