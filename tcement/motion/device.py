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
    set by the solver)."""

    def __init__(self, motions):
        self.motions = list(motions)
        leaves = [leaf for m in self.motions for leaf in m.parts()]
        self.kinds = {leaf.KIND for leaf in leaves}
        nm = max(len(self.motions), 1)
        nleaf = max(len(leaves), 1)
        rows = np.zeros((nleaf, ROW))
        kind = np.zeros(nleaf, np.int32)
        first = np.zeros(nleaf, np.int32)
        span = np.zeros((nm, 2), np.int32)  # motion k adds up leaves span[k, 0] .. span[k, 1] - 1
        times, disps = [], []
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
                times.append(t)
                disps.append(p)
                c += 1
            span[k, 1] = c
        ns = max(total, 1)
        fb = ti.FieldsBuilder()
        self.params = ti.field(ti.f64)
        fb.dense(ti.ij, (nleaf, ROW)).place(self.params)
        self.kind = ti.field(ti.i32)
        self.first = ti.field(ti.i32)
        fb.dense(ti.i, nleaf).place(self.kind, self.first)
        self.span = ti.field(ti.i32)
        fb.dense(ti.ij, (nm, 2)).place(self.span)
        self.sample_t = ti.field(ti.f64)
        self.sample_p = ti.Vector.field(3, dtype=ti.f64)
        fb.dense(ti.i, ns).place(self.sample_t, self.sample_p)
        self.dt = ti.field(ti.f64)
        fb.dense(ti.i, 1).place(self.dt)
        self._tree = fb.finalize()
        self.params.from_numpy(rows)
        self.kind.from_numpy(kind)
        self.first.from_numpy(first)
        self.span.from_numpy(span)
        if total:
            self.sample_t.from_numpy(np.concatenate(times).astype(np.float64))
            self.sample_p.from_numpy(np.concatenate(disps).astype(np.float64))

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
