"""Model (static Taichi fields, constant during a run) and State (what changes every step).

Model holds per-mass constants (mass, inverse mass, fixed flag, atom id), the links as a table
and as a CSR adjacency (each mass lists its incident links in increasing link order, with a copy
of the parameters per entry for locality), and the scene-wide constants (gravity, medium).
State holds the three rotating position buffers of position Verlet (X(n-1), X(n), X(n+1)),
the per-link state (cement broken latch, break step and position) and, for damped links, each
CSR entry's length at X(n-1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import taichi as ti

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


class Model:
    """Static description of a scene on the Taichi device. Built once by ``finalize``.

    Attributes (Taichi fields unless noted): ``mass`` kg, ``mass_inv`` 1/kg (0 for fixed),
    ``mass_fixed`` (0/1), ``mass_atom``; ``csr_start``, ``entry_nbr``, ``entry_link``,
    ``entry_type``, ``entry_rest`` m, ``entry_k`` N/m, ``entry_z`` N*s/m; per link ``link_i``,
    ``link_j`` and the cement thresholds ``link_kc``, ``link_kr``, ``link_dpeak``, ``link_dbreak``,
    ``link_dfree``. numpy copies of everything are kept in ``.np`` (a dict) and ``.links``
    (the builder's :class:`~tcement.builder.LinkTable`).
    """

    def __init__(self, builder, precision: str = "f32"):
        self.precision = precision
        self.real = real_type(precision)
        self.n = builder.mass_count
        table = builder.link_table()
        self.links = table
        self.nl = table.count
        self.gravity = builder.gravity.copy()
        self.medium_damping = builder.medium_damping
        m = builder.masses()
        fixed = builder.fixed()
        self.np = {
            "mass": m,
            "fixed": fixed,
            "atom": builder.atom_ids(),
        }
        self.types_present = sorted(set(int(t) for t in np.unique(table.type))) if self.nl else []
        self.has_damping = bool(self.nl and np.any(table.z > 0))
        self.has_cement = L.CEMENT in self.types_present
        start, nbr, lid = build_csr(self.n, table.pairs if self.nl else np.zeros((0, 2), np.int64))
        self.np.update(csr_start=start, entry_nbr=nbr, entry_link=lid)

        fb = ti.FieldsBuilder()
        R = self.real
        self.mass = _field(fb, R, self.n)
        self.mass_inv = _field(fb, R, self.n)
        self.mass_fixed = _field(fb, ti.i32, self.n)
        self.mass_atom = _field(fb, ti.i32, self.n)
        self.csr_start = _field(fb, ti.i32, self.n + 1)
        ne = 2 * self.nl
        self.n_entries = ne
        self.entry_nbr = _field(fb, ti.i32, ne)
        self.entry_link = _field(fb, ti.i32, ne)
        self.entry_type = _field(fb, ti.i32, ne)
        self.entry_rest = _field(fb, R, ne)
        self.entry_k = _field(fb, R, ne)
        self.entry_z = _field(fb, R, ne)
        self.link_i = _field(fb, ti.i32, self.nl)
        self.link_j = _field(fb, ti.i32, self.nl)
        nc = self.nl if self.has_cement else 1
        self.link_kc = _field(fb, R, nc)
        self.link_kr = _field(fb, R, nc)
        self.link_dpeak = _field(fb, R, nc)
        self.link_dbreak = _field(fb, R, nc)
        self.link_dfree = _field(fb, R, nc)
        self._tree = fb.finalize()

        inv = np.where(fixed, 0.0, 1.0 / m)
        rt = np.float32 if precision == "f32" else np.float64
        i32 = np.int32
        # one kernel writes every field (a from_numpy per field would compile one copy kernel each:
        # about 20 ms a field here); the values are rounded to the model's precision by numpy first
        per_mass_real = np.zeros((max(self.n, 1), 2), rt)
        per_mass_real[: self.n] = np.column_stack([m, inv])
        per_mass_int = np.zeros((self.n + 1, 3), i32)
        per_mass_int[: self.n, 0] = fixed
        per_mass_int[: self.n, 1] = self.np["atom"]
        per_mass_int[:, 2] = start
        e_real = np.zeros((max(ne, 1), 3), rt)
        e_int = np.zeros((max(ne, 1), 3), i32)
        l_real = np.zeros((max(nc, 1), 5), rt)
        l_int = np.zeros((max(self.nl, 1), 2), i32)
        if self.nl:
            e_real[:ne] = np.column_stack([table.rest[lid], table.k[lid], table.z[lid]])
            e_int[:ne] = np.column_stack([nbr, lid, table.type[lid]])
            l_int[: self.nl] = table.pairs
            if self.has_cement:
                l_real[: self.nl] = np.column_stack([table.kc, table.kr, table.dpeak, table.dbreak, table.dfree])
        from .model_upload import upload_kernel

        upload_kernel(self)(per_mass_real, per_mass_int, e_real, e_int, l_real, l_int)

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None


class State:
    """Per-step data: three position buffers (m) rotating as X(n-1), X(n), X(n+1), the step
    counter, and per-link state: ``link_state`` (0 intact, 1 broken), ``link_break_step`` (-1 while
    intact) and ``link_break_pos`` (m, midpoint of the two masses when it broke)."""

    def __init__(self, model: Model, positions: np.ndarray, velocities: np.ndarray, dt: float):
        R = model.real
        fb = ti.FieldsBuilder()
        # X[b, i]: buffer b (0..2) of mass i; the roles X(n-1), X(n), X(n+1) rotate by index.
        self.X = ti.Vector.field(3, dtype=R)
        fb.dense(ti.ij, (3, max(int(model.n), 1))).place(self.X)
        nl = max(model.nl, 1)
        self.link_state = _field(fb, ti.i32, nl)
        self.link_break_step = _field(fb, ti.i32, nl)
        self.link_break_pos = _field(fb, R, nl, 3)
        # length of each damped CSR entry at X(n-1), m (written by its own mass every step)
        self.entry_dprev = _field(fb, R, model.n_entries if model.has_damping else 1)
        self.blowup = ti.field(ti.i64, shape=())  # smallest step*n + mass that went non-finite
        self._tree = fb.finalize()
        self.n = model.n
        self.cur = 1  # index in self.x of X(n); X(n-1) is cur-1, X(n+1) is cur+1 (mod 3)
        self.step = 0
        self.link_break_step.fill(-1)
        self.blowup[None] = np.iinfo(np.int64).max
        self.set(positions, positions - velocities * dt)

    @property
    def b_cur(self) -> int:
        return self.cur % 3

    @property
    def b_prev(self) -> int:
        return (self.cur - 1) % 3

    def invalidate(self) -> None:
        """The host wrote device fields: forget the copies read back at this step."""
        self._reads = {}

    def _read(self, name: str, field) -> np.ndarray:
        """One read back of ``field`` per step (every measure of a frame shares it)."""
        reads = getattr(self, "_reads", None)
        if reads is None or reads.get("_at") != (self.step, self.cur):
            reads = self._reads = {"_at": (self.step, self.cur)}
        if name not in reads:
            reads[name] = field.to_numpy()
        return reads[name]

    def positions(self) -> np.ndarray:
        return self._read("X", self.X)[self.b_cur, : self.n].astype(np.float64)

    def previous_positions(self) -> np.ndarray:
        return self._read("X", self.X)[self.b_prev, : self.n].astype(np.float64)

    def link_states(self, nl: int) -> np.ndarray:
        return self._read("link_state", self.link_state)[:nl].copy()

    def set(self, x_now: np.ndarray, x_prev: np.ndarray) -> None:
        buf = self.X.to_numpy()
        buf[self.b_cur, : self.n] = x_now
        buf[self.b_prev, : self.n] = x_prev
        self.X.from_numpy(buf)
        self.invalidate()
        self.dirty = True  # the solver refreshes entry_dprev and the contact lists first

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None
