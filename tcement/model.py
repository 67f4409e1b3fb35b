"""Model (static Taichi fields, constant during a run) and State (what changes every step).

Model holds per-mass constants (mass, inverse mass, fixed flag, atom id), the links as a table
and as a CSR adjacency (each mass lists its incident links in increasing link order, with a copy
of the parameters per entry for locality), and the scene-wide constants (gravity, medium).
State holds X(n) (an anchor per mass plus an offset) and the step's displacement
D(n) = X(n) - X(n-1) of the summed form of position Verlet, double-buffered, the per-link
state (cement broken latch, break step and position) and, for damped links, each CSR entry's
length at X(n-1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import taichi as ti

from . import fieldtrees
from .device_io import (PART_ALL, PART_DAMPED, PART_FATIGUE, PART_LINKS, PART_POSITIONS, PARTS, STATE_FIELDS,
                        fields_of as _fields_of, state_download_kernel, state_upload_kernel)
from . import links as L


def real_type(precision: str):
    if precision == "f32":
        return ti.f32
    if precision == "f64":
        return ti.f64
    raise ValueError(f"precision must be 'f32' or 'f64', got {precision!r}")


def build_csr(n: int, pairs: np.ndarray):
    """CSR adjacency: for each mass the (other mass, link) entries sorted by link index.

    Returns start (n+1,), nbr (2l,), link (2l,), all int32."""
    nl = pairs.shape[0]
    owner = np.concatenate([pairs[:, 0], pairs[:, 1]])
    other = np.concatenate([pairs[:, 1], pairs[:, 0]])
    lid = np.concatenate([np.arange(nl), np.arange(nl)])
    order = np.lexsort((lid, owner))
    counts = np.bincount(owner, minlength=n)
    start = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=start[1:])
    return (start.astype(np.int32), other[order].astype(np.int32), lid[order].astype(np.int32))


def link_layout(table, reserve) -> tuple:
    """(rows, link types, damped, tires) of the link fields of a model of ``table`` (a
    :class:`~tcement.builder.LinkTable`) with ``reserve`` (a
    :class:`~tcement.builder.LinkReserve` or None): the rows are the links, or the reserve's
    capacity when more; the types, damping and fatigue are the table's and the reserve's."""
    nl = table.count
    types = set(int(v) for v in np.unique(table.type)) if nl else set()
    damped = bool(nl and np.any(table.z > 0))
    fatigue = table.has_fatigue
    rows = nl
    if reserve is not None:
        rows = max(nl, int(reserve.capacity))
        types |= set(reserve.types)
        damped = damped or bool(reserve.damped)
        fatigue = fatigue or bool(reserve.fatigue)
    return rows, tuple(sorted(types)), damped, bool(L.CEMENT in types and fatigue)


def field_layout(f) -> tuple[tuple, np.dtype]:
    """(shape, numpy dtype) of ``f.to_numpy()``, without copying the field."""
    from taichi.lang.util import to_numpy_type

    shape = tuple(f.shape)
    if isinstance(f, ti.lang.matrix.MatrixField):
        shape += (f.n,) if f.ndim == 1 else (f.n, f.m)
    return shape, np.dtype(to_numpy_type(f.dtype))


def fill_field(f, arr, n: int) -> None:
    """Write ``arr`` into the first ``n`` rows of field ``f`` (the rest zero) with one
    ``from_numpy``: no read back first (each Taichi copy kernel compiles once per field)."""
    if not n:
        return
    shape, dtype = field_layout(f)
    buf = np.zeros(shape, dtype=dtype)
    buf[:n] = arr
    f.from_numpy(buf)


def _field(fb, dtype, n, vec=0):
    if vec:
        f = ti.Vector.field(vec, dtype=dtype)
    else:
        f = ti.field(dtype=dtype)
    fb.dense(ti.i, max(int(n), 1)).place(f)
    return f


def _motion_shape(motions) -> tuple:
    """The layout of a model's motion table (see :meth:`MotionTable.shape_of`)."""
    from .motion.device import MotionTable

    return MotionTable.shape_of(motions)


def _shaker_index(builder, motions) -> int:
    """Index of the shaking table's motion in a model's motion table (the last), -1 without one."""
    return len(motions) - 1 if builder.shaker is not None else -1


class Model:
    """Static description of a scene on the Taichi device. Built once by ``finalize``.

    Attributes (Taichi fields unless noted): ``mass`` kg, ``mass_inv`` 1/kg (0 for fixed),
    ``mass_fixed`` (0/1), ``mass_atom``; ``csr_start``, ``entry_nbr``, ``entry_link``,
    ``entry_type``, ``entry_rest`` m, ``entry_k`` N/m, ``entry_z`` N*s/m; per link ``link_i``,
    ``link_j`` and the type-specific columns of :attr:`DEVICE_LINK_COLUMNS` as ``link_<column>``
    (the cement's ``link_kc``, ``link_kr``, ``link_dpeak``, ``link_dbreak``, ``link_dfree`` and the
    fatigue law's ``link_fat_m``, ``link_fat_e``, ``link_fat_h``). numpy copies of everything are kept in ``.np`` (a dict) and ``.links``
    (the builder's :class:`~tcement.builder.LinkTable`).
    """

    #: The link table's type-specific columns that live on the device, each as the field
    #: ``link_<column>`` (one value per link when the model has that part, else one stand-in),
    #: with the model flag that says whether it has it: the cement's zones and slopes, then the
    #: fatigue law. Allocation, upload and the step kernels read them by these names.
    DEVICE_LINK_COLUMNS = (("kc", "has_cement"), ("kr", "has_cement"), ("dpeak", "has_cement"),
                           ("dbreak", "has_cement"), ("dfree", "has_cement"),
                           ("fat_m", "has_fatigue"), ("fat_e", "has_fatigue"), ("fat_h", "has_fatigue"))

    #: The numpy arrays of ``.np`` and what each is to the dynamics (``Simulation.fingerprint``
    #: hashes by this, so a new array declared here is fingerprinted with no edit there):
    #: ``"scene"``, part of every fingerprint; ``"drive"``, part of it when the scene has motions
    #: (without, they hold only -1 and the positions); ``"derived"``, a function of the link
    #: table (the CSR adjacency: the table is hashed instead).
    NP_ARRAYS = {"mass": "scene", "fixed": "scene", "atom": "scene",
                 "csr_start": "derived", "entry_nbr": "derived", "entry_link": "derived",
                 "drive": "drive", "drive_origin": "drive"}
    #: The scene-wide constants (attributes) the steps read; the fingerprint hashes each, a
    #: vector as a float64 array and a number by its repr.
    CONSTANTS = ("gravity", "medium_damping")

    def __init__(self, builder, precision: str = "f32"):
        self.precision = precision
        self.real = real_type(precision)
        self._describe(builder)
        self._allocate()
        self._upload = None
        self._fill()

    @staticmethod
    def shape_of(builder, precision: str) -> tuple:
        """What the fields' sizes and the step kernels' compiled-in flags depend on: precision,
        masses, the link rows (the links, or the builder's :meth:`~tcement.SceneBuilder.reserve_links`
        room), the link types compiled in, whether any link is damped, the medium, whether the
        cement tires, whether masses are driven, the motion table's layout and which of its
        motions shakes the ground."""
        rows, types, damped, tires = link_layout(builder.link_table(), builder.link_reserve)
        motions, drive, _ = builder.drive_table()
        return (precision, int(builder.mass_count), rows, types, damped, builder.medium_damping > 0.0, tires,
                bool(np.any(drive >= 0)), _motion_shape(motions), _shaker_index(builder, motions))

    @property
    def shape(self) -> tuple:
        return (self.precision, self.n, self.link_capacity, tuple(self.types_present), self.has_damping,
                self.medium_damping > 0.0, self.has_fatigue, self.has_drive, _motion_shape(self.motion_list),
                self.shaker_index)

    def _describe(self, builder) -> None:
        """The numpy side: counts, the link table, the CSR adjacency and the per-mass arrays."""
        self.n = builder.mass_count
        table = builder.link_table()
        self.links = table
        self.nl = table.count
        self.n_entries = 2 * self.nl
        # rows of the link fields (nl, or more with a reserve: rows past nl hold no link and no
        # CSR entry points at them) and the link types, damping and fatigue compiled in
        self.link_capacity, types, damped, tires = link_layout(table, builder.link_reserve)
        self.entry_capacity = 2 * self.link_capacity
        self.gravity = builder.gravity.copy()
        self.medium_damping = builder.medium_damping
        np_arrays = {"mass": builder.masses(), "fixed": builder.fixed(), "atom": builder.atom_ids()}
        self.types_present = list(types)
        self.has_damping = damped
        self.has_cement = L.CEMENT in self.types_present
        start, nbr, lid = build_csr(self.n, table.pairs if self.nl else np.zeros((0, 2), np.int64))
        np_arrays.update(csr_start=start, entry_nbr=nbr, entry_link=lid)
        # fatigue of cement (tcement.fatigue): exponent, endurance, hysteresis per link
        self.has_fatigue = tires
        # driven masses (tcement.motion): motion index (-1: none) and the origin X0 (float64)
        motions, drive, origin = builder.drive_table()
        self.motion_list = motions
        self.has_drive = bool(np.any(drive >= 0))
        np_arrays.update(drive=drive, drive_origin=origin)
        if set(np_arrays) != set(self.NP_ARRAYS):
            raise AssertionError(f"Model.np holds {sorted(np_arrays)}, but Model.NP_ARRAYS declares "
                                 f"{sorted(self.NP_ARRAYS)}: declare each array's role there")
        self.np = {name: np_arrays[name] for name in self.NP_ARRAYS}
        self.shaker_index = _shaker_index(builder, motions)

    def _allocate(self) -> None:
        fb = ti.FieldsBuilder()
        R = self.real
        self.mass = _field(fb, R, self.n)
        self.mass_inv = _field(fb, R, self.n)
        self.mass_fixed = _field(fb, ti.i32, self.n)
        self.mass_atom = _field(fb, ti.i32, self.n)
        self.csr_start = _field(fb, ti.i32, self.n + 1)
        ne = self.entry_capacity
        self.entry_nbr = _field(fb, ti.i32, ne)
        self.entry_link = _field(fb, ti.i32, ne)
        self.entry_type = _field(fb, ti.i32, ne)
        self.entry_rest = _field(fb, R, ne)
        self.entry_k = _field(fb, R, ne)
        self.entry_z = _field(fb, R, ne)
        nl = self.link_capacity
        self.link_i = _field(fb, ti.i32, nl)
        self.link_j = _field(fb, ti.i32, nl)
        for column, flag in self.DEVICE_LINK_COLUMNS:  # link_kc ... link_fat_h: one value per link
            setattr(self, f"link_{column}", _field(fb, R, nl if getattr(self, flag) else 1))
        nd = self.n if self.has_drive else 1
        self.mass_drive = _field(fb, ti.i32, nd)
        self.drive_origin = _field(fb, ti.f64, nd, 3)
        self._tree = fb.finalize()
        from .motion.device import MotionTable

        self.motions = MotionTable(self.motion_list) if self.motion_list else None

    def device_link_columns(self) -> tuple:
        """The columns of :attr:`DEVICE_LINK_COLUMNS` this model uploads (its parts' flags set), in
        order: the columns of the upload's per-link real array."""
        return tuple(column for column, flag in self.DEVICE_LINK_COLUMNS if getattr(self, flag))

    def _fill(self) -> None:
        """Write every field, in one kernel (a from_numpy per field would compile one copy kernel
        each: about 20 ms a field here); numpy rounds the values to the model's precision first."""
        table, m, fixed = self.links, self.np["mass"], self.np["fixed"]
        start, nbr, lid = self.np["csr_start"], self.np["entry_nbr"], self.np["entry_link"]
        ne, cap = self.n_entries, self.link_capacity
        nc = cap if self.has_cement else 1
        inv = np.where(fixed, 0.0, 1.0 / m)
        rt = np.float32 if self.precision == "f32" else np.float64
        i32 = np.int32
        per_mass_real = np.zeros((max(self.n, 1), 2), rt)
        per_mass_real[: self.n] = np.column_stack([m, inv])
        per_mass_int = np.zeros((self.n + 1, 4), i32)
        per_mass_int[: self.n, 0] = fixed
        per_mass_int[: self.n, 1] = self.np["atom"]
        per_mass_int[:, 2] = start
        # every row of the fields is written: those past the links as zeros (a refilled slot
        # holds nothing of the scene before)
        e_real = np.zeros((max(2 * cap, 1), 3), rt)
        e_int = np.zeros((max(2 * cap, 1), 3), i32)
        present = self.device_link_columns()
        l_real = np.zeros((max(nc, 1), max(len(present), 1)), rt)
        l_int = np.zeros((max(cap, 1), 2), i32)
        if self.nl:
            e_real[:ne] = np.column_stack([table.rest[lid], table.k[lid], table.z[lid]])
            e_int[:ne] = np.column_stack([nbr, lid, table.type[lid]])
            l_int[: self.nl] = table.pairs
            for c, column in enumerate(present):
                l_real[: self.nl, c] = getattr(table, column)
        drive, origin = self.np["drive"], self.np["drive_origin"]
        d_origin = np.zeros((max(self.n, 1) if self.has_drive else 1, 3))
        if self.has_drive:
            per_mass_int[: self.n, 3] = drive
            d_origin[: self.n] = origin
        if self._upload is None:
            from .device_io import upload_kernel

            self._upload = upload_kernel(self)
        self._upload(per_mass_real, per_mass_int, e_real, e_int, l_real, l_int, d_origin)

    def refill(self, builder) -> None:
        """Take the values of another scene of the same :meth:`shape_of` into these fields (its
        kernels, compiled for these fields, then serve that scene too)."""
        if Model.shape_of(builder, self.precision) != self.shape:
            raise ValueError("refill: the scene's shape differs from this model's")
        self._describe(builder)
        self._fill()
        if self.motions is not None:
            self.motions.fill(self.motion_list)

    def destroy(self) -> None:
        if self._tree is not None:
            fieldtrees.release(self._tree, fieldtrees.nbytes_of(self))
            self._tree = None
        if self.motions is not None:
            self.motions.destroy()


#: How positions are split into anchor + offset (see :class:`State`).
ANCHORS = ("shared", "per_mass")


class State:
    """Per-step data of the summed form of the paper's position Verlet.

    The paper's recurrence ``X(n+1) = 2X(n) - X(n-1) + T^2 F/m`` is kept as two sums,
    ``D(n+1) = D(n) + T^2 F/m`` and ``X(n+1) = X(n) + D(n+1)``, with ``D(n) = X(n) - X(n-1)`` the
    step's displacement (m). Both are the same scheme in exact arithmetic; in f32 the summed form
    rounds T^2 F/m against D, whose size follows the motion, instead of against a position of
    order one (where a step's gravity, 1e-7 m at T = 1e-4 s, is about one rounding step).

    Positions are stored as ``anchor + offset``: ``anchor`` (m, one per mass) is set by the host
    whenever it writes positions, and ``offset`` is what the kernels move. With ``anchors=
    "shared"`` (the default) every mass has the same anchor, the centre of the scene's bounding
    box, and a link's vector is the difference of two offsets: a scene far from the origin keeps
    the precision of one near it, at no cost per link. With ``"per_mass"`` each mass is anchored
    where it was put and a link's vector is ``(anchor_i - anchor_j) + (offset_i - offset_j)``,
    as precise as the link's own length wherever the masses are (objects far apart or far from
    where they started), at about a fifth more time per link-step in f32 (measured).

    Fields: ``anchor`` (n,), ``offset`` and ``disp`` (2, n): buffer ``cur`` holds step n, the
    other receives step n+1; the step counter; per link ``link_state`` (0 intact, 1 broken),
    ``link_break_step`` (-1 while intact) and ``link_break_pos`` + ``link_break_anchor`` (m, the
    midpoint of the two masses when it broke: see :meth:`break_positions`); for damped links each
    CSR entry's length at X(n-1), ``entry_dprev`` (m); with fatigue (:mod:`tcement.fatigue`), per
    link and double-buffered like the positions, the damage ``link_damage`` (int32 counts of
    1/UNIT) and the cycle counter ``link_cycle`` (valley, running peak; a peak < 0 while
    falling)."""

    #: Per-step device fields of a state (snapshots and checkpoints carry all of them).
    FIELDS = ("anchor", "offset", "disp", "link_state", "link_break_step", "link_break_pos",
              "link_break_anchor", "entry_dprev", "link_damage", "link_cycle")
    #: The fields of those that hold one value per link.
    LINK_FIELDS = ("link_state", "link_break_step", "link_break_pos", "link_break_anchor")
    #: The per-link fields kept in two buffers (2, links): the fatigue counter.
    LINK_BUFFERED_FIELDS = ("link_damage", "link_cycle")
    #: What the per-step fields hold in a new state (0 for those not named; ``anchor``,
    #: ``offset`` and ``disp`` are written by :meth:`set`). :meth:`reset` writes the same, so a
    #: state reused for the next scene (:mod:`tcement.slots`) starts as a new one. (The fatigue
    #: counter starts at 0: no damage, rising from the valley 0 with the running peak 0.)
    INITIAL = {"link_break_step": -1}

    def __init__(self, model: Model, positions: np.ndarray, velocities: np.ndarray, dt: float,
                 anchors: str = "shared"):
        R = model.real
        fb = ti.FieldsBuilder()
        n = max(int(model.n), 1)
        if anchors not in ANCHORS:
            raise ValueError(f"anchors must be one of {ANCHORS}, got {anchors!r}")
        #: "shared": one anchor for every mass, the centre of the scene's bounding box (link
        #: vectors are offset differences: no cost per link); "per_mass": each mass anchored
        #: where the host last put it (link vectors as precise as the links wherever they are).
        self.anchors = anchors
        self.anchored = anchors == "per_mass"
        self.anchor = ti.Vector.field(3, dtype=R)
        fb.dense(ti.i, n).place(self.anchor)
        # offset[b, i], disp[b, i]: buffer b (0, 1) of mass i; the roles n / n+1 swap every step.
        self.offset = ti.Vector.field(3, dtype=R)
        self.disp = ti.Vector.field(3, dtype=R)
        fb.dense(ti.ij, (2, n)).place(self.offset)
        fb.dense(ti.ij, (2, n)).place(self.disp)
        nl = max(model.link_capacity, 1)
        self.link_state = _field(fb, ti.i32, nl)
        self.link_break_step = _field(fb, ti.i32, nl)
        # where a cement link broke, m: the midpoint of its masses' offsets and, apart, of their
        # anchors (each a sum of two numbers, which both ends and every compiled kernel round
        # alike; the host adds them)
        self.link_break_pos = _field(fb, R, nl, 3)
        self.link_break_anchor = _field(fb, R, nl, 3)
        # length of each damped CSR entry at X(n-1), m (written by its own mass every step)
        self.entry_dprev = _field(fb, R, model.entry_capacity if model.has_damping else 1)
        nf = model.link_capacity if model.has_fatigue else 1
        self.has_fatigue = model.has_fatigue
        self.link_damage = ti.field(ti.i32)
        self.link_cycle = ti.Vector.field(2, dtype=R)
        fb.dense(ti.ij, (2, nf)).place(self.link_damage, self.link_cycle)
        self.blowup = ti.field(ti.i64, shape=())  # smallest step*n + mass that went non-finite
        self._tree = fb.finalize()
        self.n = model.n
        self.real_np = np.dtype(np.float32 if model.precision == "f32" else np.float64)
        self._copy = None  # (download, upload): the state kernels, made at first use
        self.reset(positions, velocities, dt)

    def reset(self, positions: np.ndarray, velocities: np.ndarray, dt: float) -> None:
        """Back to the state of a new one at ``positions`` with ``velocities`` (m/s): every field
        of :attr:`FIELDS` as a new State has it (:attr:`INITIAL`), so a scene reusing these
        fields gives the bits of new ones."""
        self.cur = 0  # buffer of step n; the other one receives step n+1
        self.step = 0
        arrays = self._arrays(PART_ALL)  # (zeros)
        for name, value in self.INITIAL.items():
            arrays[name][...] = value
        self._put_positions(arrays, positions, positions - velocities * dt)
        self._upload(arrays, PART_ALL)
        self.blowup[None] = np.iinfo(np.int64).max
        self.invalidate()
        self.dirty = True  # the solver refreshes entry_dprev and the contact lists first

    @property
    def b_cur(self) -> int:
        return self.cur % 2

    def invalidate(self) -> None:
        """The host wrote device fields: forget the copies read back at this step."""
        self._reads = {}

    # ------------------------------------------------------------------ device copies
    def _arrays(self, parts: int) -> dict:
        """Numpy arrays of the fields' shapes and types, zeros, for the fields of ``parts``; the
        other fields get a one-element stand-in of the same dimensions (the kernels leave it)."""
        names = _fields_of(parts)
        out = {}
        for name in self.FIELDS:
            shape, dtype = field_layout(getattr(self, name))
            out[name] = np.zeros(shape if name in names else (1,) * len(shape), dtype)
        return out

    def _kernels(self):
        """(download, upload) of :mod:`tcement.device_io`, or None where ``FIELDS`` is not what
        they copy."""
        if self.FIELDS != STATE_FIELDS:
            return None
        if self._copy is None:
            self._copy = (state_download_kernel(self), state_upload_kernel(self))
        return self._copy

    def _download(self, parts: int) -> dict:
        """The fields of ``parts`` read back in one launch (numpy, the fields' shapes and types)."""
        kernels = self._kernels()
        if kernels is None:  # fields the kernels do not know: one to_numpy each
            return {name: getattr(self, name).to_numpy() for name in _fields_of(parts)}
        arrays = self._arrays(parts)
        kernels[0](*(arrays[name] for name in self.FIELDS), parts)
        return {name: arrays[name] for name in _fields_of(parts)}

    def _upload(self, arrays: dict, parts: int) -> None:
        """Write the fields of ``parts`` from ``arrays`` (numpy, the fields' shapes) in one launch."""
        names = _fields_of(parts)
        kernels = self._kernels()
        if kernels is None:
            for name in names:
                getattr(self, name).from_numpy(np.asarray(arrays[name]))
            return
        stand_in = self._arrays(0)
        kernels[1](*(np.ascontiguousarray(arrays[name], stand_in[name].dtype) if name in names else stand_in[name]
                     for name in self.FIELDS), parts)

    def _read(self, name: str) -> np.ndarray:
        """One read back of the state per step, which every measure of a frame shares: positions,
        links and the fatigue counter in one launch (the damped lengths apart, when asked)."""
        reads = getattr(self, "_reads", None)
        if reads is None or reads.get("_at") != (self.step, self.cur):
            reads = self._reads = {"_at": (self.step, self.cur)}
        if name not in reads:
            parts = PART_DAMPED if name in PARTS[PART_DAMPED] else (
                PART_POSITIONS | PART_LINKS | (PART_FATIGUE if self.has_fatigue else 0))
            got = self._download(parts)
            for k in ("offset", "disp"):
                if k in got:
                    got[k] = got[k][self.b_cur, : self.n]
            for k, arr in got.items():
                reads.setdefault(k, arr)
        return reads[name]

    def positions(self) -> np.ndarray:
        """X(n) = anchor + offset, (n, 3) float64, m."""
        key = "_x"
        reads = getattr(self, "_reads", None)
        if reads is not None and reads.get("_at") == (self.step, self.cur) and key in reads:
            return reads[key].copy()
        x = self._read("anchor")[: self.n].astype(np.float64) + self._read("offset").astype(np.float64)
        self._reads[key] = x
        return x.copy()

    def displacements(self) -> np.ndarray:
        """D(n) = X(n) - X(n-1), (n, 3) float64, m."""
        return self._read("disp").astype(np.float64)

    def previous_positions(self) -> np.ndarray:
        """X(n-1) = X(n) - D(n), (n, 3) float64, m."""
        return self.positions() - self.displacements()

    def break_positions(self, nl: int) -> np.ndarray:
        """Where each link broke (midpoint of its two masses then), (nl, 3) float64, m; rows of
        intact links are meaningless."""
        return (self._read("link_break_pos")[:nl].astype(np.float64)
                + self._read("link_break_anchor")[:nl].astype(np.float64))

    def break_steps(self, nl: int) -> np.ndarray:
        """The step at which each link broke, -1 while intact, (nl,) int32."""
        return self._read("link_break_step")[:nl].copy()

    def link_states(self, nl: int) -> np.ndarray:
        return self._read("link_state")[:nl].copy()

    def damages(self, nl: int) -> np.ndarray:
        """Damage of every link at step n, float64 in [0, 1] (zeros without fatigue)."""
        if not self.has_fatigue:
            return np.zeros(nl)
        from .fatigue import UNIT

        counts = self._read("link_damage")[self.b_cur, :nl]
        return counts.astype(np.float64) / UNIT

    def set(self, x_now: np.ndarray, x_prev: np.ndarray) -> None:
        """Write X(n) and X(n-1) (m, float64): the anchor becomes X(n) rounded to the model's
        precision, the offset the rounding residual, and D(n) = X(n) - X(n-1) rounded once."""
        arrays = self._arrays(PART_POSITIONS)
        self._put_positions(arrays, x_now, x_prev)
        self._upload(arrays, PART_POSITIONS)
        self.invalidate()
        self.dirty = True  # the solver refreshes entry_dprev and the contact lists first

    def _put_positions(self, arrays: dict, x_now, x_prev) -> None:
        """Write X(n) and X(n-1), split as :meth:`set` says, into ``arrays``' anchor, offset and
        disp (zeros, the fields' shapes): buffer ``cur`` holds them, the other stays zero."""
        x_now = np.asarray(x_now, np.float64)
        disp = x_now - np.asarray(x_prev, np.float64)
        rt = self.real_np
        if self.anchored:
            anchor = x_now.astype(rt)
        else:
            lo, hi = (x_now.min(0), x_now.max(0)) if len(x_now) else (np.zeros(3), np.zeros(3))
            anchor = np.broadcast_to((0.5 * (lo + hi)).astype(rt), x_now.shape)
        b = self.b_cur
        arrays["anchor"][: self.n] = anchor
        arrays["offset"][b, : self.n] = (x_now - anchor.astype(np.float64)).astype(rt)
        arrays["disp"][b, : self.n] = disp.astype(rt)

    def snapshot(self) -> dict:
        """Every per-step field (numpy, the model's precision), the buffer index, step and
        blow-up code: what :meth:`restore` needs to continue bit for bit."""
        out = self._download(PART_ALL)
        out.update(cur=int(self.cur), step=int(self.step), blowup=int(self.blowup[None]))
        return out

    def rows_in_use(self, name: str, links: int, entries: int) -> tuple[int, int, int]:
        """(axis, rows of the field, rows in use) of field ``name`` for a model of ``links``
        links and ``entries`` CSR entries: a field sized for a reserve
        (:meth:`tcement.SceneBuilder.reserve_links`) has more link or entry rows than are in use
        (at least one, as a field of no links has); any other field uses all its rows."""
        shape, _ = field_layout(getattr(self, name))
        if name in self.LINK_FIELDS or name in self.LINK_BUFFERED_FIELDS:
            axis, used = (1 if name in self.LINK_BUFFERED_FIELDS else 0), links
        elif name == "entry_dprev":
            axis, used = 0, entries
        else:
            return 0, shape[0], shape[0]
        rows = shape[axis]
        return axis, rows, (min(rows, max(int(used), 1)) if rows > 1 else rows)

    def trimmed(self, snap: dict, links: int, entries: int) -> dict:
        """``snap`` (a :meth:`snapshot`) with the link and entry rows past those in use left out:
        the state as a scene without a reserve has it (what ``Simulation.get_state`` saves).
        (Until its links are set, a reserve that alone brings damping or fatigue in gives the
        damped lengths or the fatigue counter rows that a scene without it has not: such a state
        goes back only into a scene with the same reserve.)"""
        out = dict(snap)
        for name in self.FIELDS:
            axis, rows, used = self.rows_in_use(name, links, entries)
            if used < rows:
                out[name] = np.take(snap[name], np.arange(used), axis=axis)
        return out

    def padded(self, snap: dict, links: int, entries: int) -> dict:
        """The inverse of :meth:`trimmed`: the rows past those in use as a new state has them
        (:attr:`INITIAL`), so the fields' shapes are whole again."""
        out = dict(snap)
        for name in self.FIELDS:
            axis, rows, used = self.rows_in_use(name, links, entries)
            arr = np.asarray(snap[name])
            if used < rows and arr.ndim > axis and arr.shape[axis] == used:
                shape, dtype = field_layout(getattr(self, name))
                full = np.full(shape, self.INITIAL.get(name, 0), dtype)
                index = [slice(None)] * len(shape)
                index[axis] = slice(0, used)
                full[tuple(index)] = arr
                out[name] = full
        return out

    def restore(self, snap: dict, check=None) -> None:
        """Load a :meth:`snapshot` (``check(field, array, name)`` may validate each array first)."""
        if check is not None:
            for name in self.FIELDS:
                check(getattr(self, name), snap[name], name)
        self._upload(snap, PART_ALL)
        self.cur, self.step = int(snap["cur"]), int(snap["step"])
        self.blowup[None] = int(snap["blowup"])
        self.invalidate()

    def destroy(self) -> None:
        if self._tree is not None:
            fieldtrees.release(self._tree, fieldtrees.nbytes_of(self))
            self._tree = None
