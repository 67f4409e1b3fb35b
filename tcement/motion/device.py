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
    :meth:`tcement.motion.Motion.row`), the sample tables of :class:`~tcement.motion.Samples`,
    and the time step (float64, set by the solver)."""

    def __init__(self, motions):
        self.motions = list(motions)
        self.kinds = {m.KIND for m in self.motions}
        nm = max(len(self.motions), 1)
        rows = np.zeros((nm, ROW))
        kind = np.zeros(nm, np.int32)
        first = np.zeros(nm, np.int32)
        times, disps = [], []
        total = 0
        for k, m in enumerate(self.motions):
            rows[k] = m.row()
            kind[k] = m.KIND
            t, p = m.samples()
            first[k] = total
            total += len(t)
            times.append(t)
            disps.append(p)
        ns = max(total, 1)
        fb = ti.FieldsBuilder()
        self.params = ti.field(ti.f64)
        fb.dense(ti.ij, (nm, ROW)).place(self.params)
        self.kind = ti.field(ti.i32)
        self.first = ti.field(ti.i32)
        fb.dense(ti.i, nm).place(self.kind, self.first)
        self.sample_t = ti.field(ti.f64)
        self.sample_p = ti.Vector.field(3, dtype=ti.f64)
        fb.dense(ti.i, ns).place(self.sample_t, self.sample_p)
        self.dt = ti.field(ti.f64)
        fb.dense(ti.i, 1).place(self.dt)
        self._tree = fb.finalize()
        self.params.from_numpy(rows)
        self.kind.from_numpy(kind)
        self.first.from_numpy(first)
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
        P, kind, first, st, sp, dt = self.params, self.kind, self.first, self.sample_t, self.sample_p, self.dt
        has_sin = SINUSOID in self.kinds
        has_samples = SAMPLES in self.kinds

        @ti.func
        def at(k, step):
            t = ti.cast(step, ti.f64) * dt[0]
            out = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)
            if ti.static(has_sin):
                if kind[k] == SINUSOID:
                    s = t - P[k, 5]
                    if s >= 0.0:
                        r = ti.cast(1.0, ti.f64)
                        if P[k, 6] > 0.0:
                            r = ti.min(s * P[k, 6], ti.cast(1.0, ti.f64))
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

        return at
