"""Device table of the motions of one model (drives and the shaking ground) and the Taichi func
that evaluates them.

Motions are evaluated in float64 whatever the model's precision: the phase of a sinusoid after
many steps (``2 pi f t``, hundreds of radians) and the difference of two positions a step apart
(a driven mass's displacement D(n+1)) both lose several digits in float32. Only the results are
rounded to the model's precision.
"""

from __future__ import annotations

import numpy as np
import taichi as ti

from . import ROW, SAMPLES, SINUSOID


class MotionTable:
    """The motions of a model on the device: one row of parameters per motion (see
    :meth:`tcement.motion.Motion.row`; a :class:`~tcement.motion.MotionSum` is the range of its
    parts), the sample tables of :class:`~tcement.motion.Samples`, and the time step (float64,
    set by the solver). :meth:`fill` writes other motions of the same :meth:`shape_of` into
    the same fields (a model reused for the next scene, :mod:`tcement.slots`)."""

    def __init__(self, motions):
        self._shape = MotionTable.shape_of(motions)
        kinds, nm, nleaf, ns = self._shape
        self.kinds = set(kinds)
        fb = ti.FieldsBuilder()
        self.params = ti.field(ti.f64)
        fb.dense(ti.ij, (max(nleaf, 1), ROW)).place(self.params)
        self.kind = ti.field(ti.i32)
        self.first = ti.field(ti.i32)
        fb.dense(ti.i, max(nleaf, 1)).place(self.kind, self.first)
        self.span = ti.field(ti.i32)
        fb.dense(ti.ij, (max(nm, 1), 2)).place(self.span)
        self.sample_t = ti.field(ti.f64)
        self.sample_p = ti.Vector.field(3, dtype=ti.f64)
        fb.dense(ti.i, max(ns, 1)).place(self.sample_t, self.sample_p)
        self.dt = ti.field(ti.f64)
        fb.dense(ti.i, 1).place(self.dt)
        self._tree = fb.finalize()
        self.fill(motions)

    @staticmethod
    def shape_of(motions) -> tuple:
        """(kinds of the leaves present, motions, leaves, samples): what the table's fields and
        its compiled func depend on."""
        leaves = [leaf for m in motions for leaf in m.parts()]
        return (tuple(sorted({leaf.KIND for leaf in leaves})), len(motions), len(leaves),
                sum(len(leaf.samples()[0]) for leaf in leaves))

    def fill(self, motions) -> None:
        """Write ``motions`` (of this table's :meth:`shape_of`) into the fields."""
        if MotionTable.shape_of(motions) != self._shape:
            raise ValueError("MotionTable.fill: the motions differ in shape from this table's")
        self.motions = list(motions)
        _, nm, nleaf, ns = self._shape
        ns = max(ns, 1)
        rows = np.zeros((nleaf, ROW))
        kind = np.zeros(nleaf, np.int32)
        first = np.zeros(nleaf, np.int32)
        span = np.zeros((nm, 2), np.int32)  # motion k adds up leaves span[k, 0] .. span[k, 1] - 1
        times, disps = [np.zeros(0)], [np.zeros((0, 3))]
        total = 0
        c = 0
        for k, m in enumerate(self.motions):
            span[k, 0] = c
            for leaf in m.parts():
                rows[c] = leaf.row()
                kind[c] = leaf.KIND
                t, p = leaf.samples()
                first[c] = total
                total += len(t)
                times.append(np.asarray(t, np.float64).reshape(-1))
                disps.append(np.asarray(p, np.float64).reshape(-1, 3))
                c += 1
            span[k, 1] = c
        st = np.zeros(ns)
        sp = np.zeros((ns, 3))
        st[:total] = np.concatenate(times)
        sp[:total] = np.concatenate(disps)
        self.params.from_numpy(rows)
        self.kind.from_numpy(kind)
        self.first.from_numpy(first)
        self.span.from_numpy(span)
        self.sample_t.from_numpy(st)
        self.sample_p.from_numpy(sp)

    def set_dt(self, dt: float) -> None:
        self.dt.from_numpy(np.array([float(dt)]))

    def displacement(self, k: int, t) -> np.ndarray:
        """numpy p(t) of motion ``k`` (m)."""
        return self.motions[k].displacement(t)

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None

    def make_func(self):
        """``at(k, step) -> p`` (float64 3-vector, m): motion k's displacement at time
        ``step * dt``."""
        P, kind, first, st, sp, dt, span = (self.params, self.kind, self.first, self.sample_t, self.sample_p,
                                            self.dt, self.span)
        has_sin = SINUSOID in self.kinds
        has_samples = SAMPLES in self.kinds

        @ti.func
        def leaf(k, t):
            out = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)
            if ti.static(has_sin):
                if kind[k] == SINUSOID:
                    s = t - P[k, 5]
                    dur = P[k, 7]  # < 0: for ever
                    if s >= 0.0 and (dur < 0.0 or s < dur):
                        r = ti.cast(1.0, ti.f64)
                        if P[k, 6] > 0.0:
                            r = ti.min(s * P[k, 6], r)
                            if dur >= 0.0:
                                r = ti.min((dur - s) * P[k, 6], r)
                        a = r * ti.sin(P[k, 3] * s + P[k, 4])
                        out = ti.Vector([a * P[k, 0], a * P[k, 1], a * P[k, 2]], dt=ti.f64)
            if ti.static(has_samples):
                if kind[k] == SAMPLES:
                    lo = first[k]
                    hi = lo + ti.cast(P[k, 7], ti.i32) - 1
                    if t <= st[lo]:
                        out = sp[lo]
                    elif t >= st[hi]:
                        out = sp[hi]
                    else:
                        while hi - lo > 1:  # st[lo] < t < st[hi]
                            mid = (lo + hi) // 2
                            if st[mid] <= t:
                                lo = mid
                            else:
                                hi = mid
                        w = (t - st[lo]) / (st[hi] - st[lo])
                        out = sp[lo] + w * (sp[hi] - sp[lo])
            return out

        @ti.func
        def at(k, step):
            t = ti.cast(step, ti.f64) * dt[0]
            out = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)
            for c in range(span[k, 0], span[k, 1]):
                out += leaf(c, t)
            return out

        return at
