"""Solver: advances a State by the paper's position Verlet, ``X(n+1) = 2X(n) - X(n-1) + T^2 F/m``.

Forces are gathered, never scattered: each mass walks its CSR list of incident links in a fixed
order and evaluates every link itself from its neighbours' positions (each link is evaluated
from both ends; both see the same ``|X1 - X2|`` bit for bit, so latched cement states are decided
identically). No float atomics, so results are bit-identical run to run and across thread
counts. Several steps are fused in one kernel launch (a static unroll over three rotating
position buffers). Link types absent from the model are compiled out.
"""


import numpy as np
import taichi as ti

from . import links as L
from .model import Model, State

POSITION_LIMIT = 1.0e6  # m: a mass further than this from the origin counts as a blow-up


#: Steps per launch of the middle kernel, used when a full fused launch is not safe (fast masses
#: between two collision-grid checks) but a few steps are.
MID_FUSED = 3


class Solver:
    """Compiles the step kernels of one model. ``fused`` (a multiple of 3) steps per launch."""

    def __init__(self, model: Model, state: State, dt: float, substeps: int = 9, builder=None):
        from .environment import make_environment

        self.model = model
        self.state = state
        self.dt = float(dt)
        if int(substeps) < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps!r}")
        self.fused = int(substeps)
        self.launches = {"fused": 0, "mid": 0, "one": 0}  # kernel launches of each size so far
        self.builder = builder
        self.env = make_environment(builder, model, state, dt) if builder is not None else None
        self._build()

    def _grow_grid(self) -> None:
        """A grid cell overflowed: double the cell capacity and recompile (no contact lost: the
        overflow is caught right after binning, before any force is computed)."""
        from .environment import make_environment

        cap = self.env.capacity * 2
        grown = self.env.grid_growths + 1
        self.env.destroy()
        self.env = make_environment(self.builder, self.model, self.state, self.dt, capacity=cap)
        self.env.grid_growths = grown
        self._tree.destroy()
        self._build()

    # ------------------------------------------------------------------ kernels
    def _build(self) -> None:
        M, S = self.model, self.state
        R = M.real
        n = M.n
        T = self.dt
        T2 = T * T
        inv_T = 1.0 / T
        gx, gy, gz = (float(v) for v in M.gravity)
        med = float(M.medium_damping)
        has_med = med > 0.0
        types = set(M.types_present)
        single_type = len(types) == 1
        single_code = min(types) if types else 0
        has_ve = L.VISCO_ELASTIC in types
        has_buf = L.BUFFER in types
        has_veb = L.VISCO_ELASTIC_BUFFER in types
        has_cem = L.CEMENT in types
        has_damp = M.has_damping
        has_links = M.nl > 0
        lim2 = POSITION_LIMIT ** 2
        # Float constants live in a field of the model's precision: a Python float literal in a
        # kernel would be rounded to Taichi's default f32.
        fb = ti.FieldsBuilder()
        consts = ti.field(R)
        fb.dense(ti.i, 8).place(consts)
        self._tree = fb.finalize()
        consts.from_numpy(np.array([T, T2, inv_T, gx, gy, gz, med, 0.0], dtype=consts.to_numpy().dtype))
        self.consts = consts
        env = self.env
        has_env = env is not None and env.active
        env_force = env_finish = None
        if has_env:
            env_force, env_finish = env.make_funcs(M, S)

        mass_inv, mass_fixed = M.mass_inv, M.mass_fixed
        start, e_nbr, e_link, e_type = M.csr_start, M.entry_nbr, M.entry_link, M.entry_type
        e_rest, e_k, e_z = M.entry_rest, M.entry_k, M.entry_z
        c_kc, c_kr, c_dpeak, c_dbreak, c_dfree = (M.link_kc, M.link_kr, M.link_dpeak,
                                                   M.link_dbreak, M.link_dfree)
        lstate, lstep, lpos = S.link_state, S.link_break_step, S.link_break_pos
        X = S.X
        blowup = S.blowup

        @ti.func
        def link_scalar(e, t, d, dp, xi, xj, step, inv_T):
            """Scalar force (> 0 repulsive) of CSR entry e at distance d (d(n-1) = dp)."""
            fs = ti.cast(0.0, R)
            if ti.static(has_ve):
                if t == L.VISCO_ELASTIC:
                    fs = -e_k[e] * (d - e_rest[e])
                    if ti.static(has_damp):
                        fs -= e_z[e] * (d - dp) * inv_T
            if ti.static(has_buf):
                if t == L.BUFFER:
                    if d < e_rest[e]:
                        fs = -e_k[e] * (d - e_rest[e])
            if ti.static(has_veb):
                if t == L.VISCO_ELASTIC_BUFFER:
                    if d < e_rest[e]:
                        fs = -e_k[e] * (d - e_rest[e])
                        if ti.static(has_damp):
                            fs -= e_z[e] * (d - dp) * inv_T
            if ti.static(has_cem):
                if t == L.CEMENT:
                    l = e_link[e]
                    if lstate[l] == 0:
                        d0 = e_rest[e]
                        if d >= c_dfree[l]:
                            # Zone 4 reached: latch for ever (both ends write the same values).
                            lstate[l] = 1
                            lstep[l] = step
                            lpos[l] = 0.5 * (xi + xj)
                        elif d >= c_dbreak[l]:
                            fs = c_kr[l] * ti.min(d - c_dbreak[l], c_dfree[l] - d)
                        else:
                            if d < d0:
                                fs = -c_kc[l] * (d - d0)
                            elif d < c_dpeak[l]:
                                fs = -e_k[e] * (d - d0)
                            else:
                                fs = -e_k[e] * (c_dpeak[l] - d0) * (c_dbreak[l] - d) / (
                                    c_dbreak[l] - c_dpeak[l])
                            if ti.static(has_damp):
                                fs -= e_z[e] * (d - dp) * inv_T
            return fs

        @ti.func
        def substep(bp, bc, bn, step):
            for i in range(n):
                cT2, cinvT = consts[1], consts[2]
                g_vec = ti.Vector([consts[3], consts[4], consts[5]])
                cmed = consts[6]
                xi = X[bc, i]
                if mass_fixed[i] != 0:
                    X[bn, i] = xi
                else:
                    xpi = X[bp, i]
                    f = ti.Vector([0.0, 0.0, 0.0], dt=R)
                    if ti.static(has_links):
                        for e in range(start[i], start[i + 1]):
                            j = e_nbr[e]
                            xj = X[bc, j]
                            dx = xi - xj
                            d = ti.sqrt(dx.dot(dx))
                            dp = ti.cast(0.0, R)
                            if ti.static(has_damp):
                                if e_z[e] != 0.0:
                                    dpx = xpi - X[bp, j]
                                    dp = ti.sqrt(dpx.dot(dpx))
                            t = single_code
                            if ti.static(not single_type):
                                t = e_type[e]
                            fs = link_scalar(e, t, d, dp, xi, xj, step, cinvT)
                            if d > 0.0:
                                f += (fs / d) * dx
                    fn = ti.cast(0.0, R)
                    if ti.static(has_env):
                        fe = env_force(i, xi, xpi, bc, bp)
                        f += ti.Vector([fe[0], fe[1], fe[2]])
                        fn = fe[3]
                    acc = f * mass_inv[i] + g_vec
                    if ti.static(has_med):
                        acc -= (cmed * cinvT * mass_inv[i]) * (xi - xpi)
                    xnew = 2.0 * xi - xpi + cT2 * acc
                    if ti.static(has_env):
                        xnew = env_finish(i, xi, xnew, fn, cT2)
                    X[bn, i] = xnew
                    if not (xnew.dot(xnew) < lim2):
                        ti.atomic_min(blowup[None], ti.cast(step, ti.i64) * n + i)

        fused = self.fused

        @ti.kernel
        def advance_fused(b0: ti.i32, step0: ti.i32):
            for s in ti.static(range(fused)):
                substep((b0 + s) % 3, (b0 + s + 1) % 3, (b0 + s + 2) % 3, step0 + s)

        @ti.kernel
        def advance_one(b0: ti.i32, step0: ti.i32):
            substep(b0, (b0 + 1) % 3, (b0 + 2) % 3, step0)

        @ti.kernel
        def advance_mid(b0: ti.i32, step0: ti.i32):
            for s in ti.static(range(MID_FUSED)):
                substep((b0 + s) % 3, (b0 + s + 1) % 3, (b0 + s + 2) % 3, step0 + s)

        self._advance_fused = advance_fused
        self._advance_one = advance_one
        # compiled on first use only (Taichi compiles at the first call): scenes whose masses
        # move fast for a while (impacts) run MID_FUSED steps per launch instead of single ones
        self._advance_mid = advance_mid if self.fused > MID_FUSED else None
        self._kernels = {"fused": (advance_fused, fused), "mid": (self._advance_mid, MID_FUSED),
                         "one": (advance_one, 1)}

    # ------------------------------------------------------------------ stepping
    def _plan(self, want: int) -> int:
        """Steps that may run before the next check (rebuilding the collision grid if needed)."""
        if self.env is None or not self.env.active:
            return want
        while True:
            k = self.env.plan(self.state, want)
            if k is not None:
                return k
            self._grow_grid()

    def _launch(self, kind: str) -> None:
        """One launch of the fused, middle or single-step kernel, and its bookkeeping."""
        S = self.state
        kernel, k = self._kernels[kind]
        self.launches[kind] += 1
        kernel(S.b_prev, S.step)
        S.cur = (S.cur + k) % 3
        S.step += k

    def compile_kernels(self) -> int:
        """Compile every kernel a run may launch (grid build and check, fused, middle and single
        step) by launching each once; advances the state by the steps taken (returned). For
        benchmarks that time stepping alone."""
        S = self.state
        s0 = S.step
        if self.env is not None and self.env.has_contacts:
            self.env.built = False
        self._plan(self.fused)
        for kind in ("fused", "mid", "one"):
            if kind != "mid" or self._advance_mid is not None:
                self._launch(kind)
        return S.step - s0

    def advance(self, nsteps: int) -> None:
        """Advance ``nsteps`` steps. Positions stay on the device. Steps run ``fused`` per launch;
        when masses move too fast for a fused launch between two grid checks, the safe number of
        single-step launches runs before the next check."""
        S = self.state
        done = 0
        while done < nsteps:
            left = nsteps - done
            k = self._plan(min(self.fused, left) if left >= self.fused else left)
            k = max(1, min(k, left))
            if k == self.fused:
                self._launch("fused")
            else:
                m = k
                if self._advance_mid is not None:
                    while m >= MID_FUSED:
                        self._launch("mid")
                        m -= MID_FUSED
                for _ in range(m):
                    self._launch("one")
            done += k
            if S.blowup[None] != np.iinfo(np.int64).max:
                return
