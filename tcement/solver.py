"""Solver: advances a State by the paper's position Verlet, ``X(n+1) = 2X(n) - X(n-1) + T^2 F/m``,
written in its summed form: ``D(n+1) = D(n) + T^2 F/m``, ``X(n+1) = X(n) + D(n+1)`` with
``D(n) = X(n) - X(n-1)`` kept as state (the same recurrence in exact arithmetic; in f32 the
gravity of a step is no longer lost against the size of a position, see :class:`State`).
Positions are an anchor plus an offset that the kernels move; link vectors are offset
differences, plus ``anchor_i - anchor_j`` when the state has per-mass anchors.

Forces are gathered, never scattered: each mass walks its CSR list of incident links in a fixed
order and evaluates every link itself from its neighbours' positions (each link is evaluated
from both ends; both see the same ``|X1 - X2|`` bit for bit, so latched cement states are decided
identically). No float atomics, so results are bit-identical run to run, across thread counts and
between the two ways of executing a step:

* ``serial``: one kernel launch runs many steps as plain loops on one thread (a runtime loop over
  steps, the two state buffers swapping by index). No thread-pool dispatch at all: on a CPU
  a parallel loop has a fixed cost of tens of microseconds, more than a whole step of a small
  scene.
* ``parallel``: ``fused`` steps per launch (a static unroll), each step one parallel loop over
  the masses. Large scenes on several cores, and GPUs.

Damped links read their length at the previous step from ``State.entry_dprev`` (written by the
same mass one step earlier, so the same bits) instead of gathering X(n-1) again. The contact
grid is checked and rebuilt inside the launch (see :mod:`tcement.environment.contacts`). Link
types and environment parts absent from the model are compiled out.
"""

import numpy as np
import taichi as ti

from . import links as L
from .model import Model, State

POSITION_LIMIT = 1.0e6  # m: a mass further than this from the origin counts as a blow-up
#: Most steps one serial launch runs, and the link and mass evaluations it aims at (a launch of
#: tens of milliseconds: Ctrl-C is seen between launches).
SERIAL_CHUNK = 4096
SERIAL_WORK = 8_000_000
NO_BLOWUP = np.iinfo(np.int64).max
EXECUTIONS = ("serial", "parallel")


class Solver:
    """Compiles the step kernels of one model. ``execution``: "serial" or "parallel";
    ``steps_per_launch``: time steps per launch in parallel execution (``substeps``, its old
    name, still works and warns)."""

    def __init__(self, model: Model, state: State, dt: float, steps_per_launch: int | None = None, builder=None,
                 execution: str = "parallel", gpu: bool = False, substeps: int | None = None):
        from .environment import make_environment

        if execution not in EXECUTIONS:
            raise ValueError(f"execution must be one of {EXECUTIONS}, got {execution!r}")
        if gpu and execution == "serial":
            raise ValueError("serial execution is for CPUs; on a GPU loops stay parallel")
        self.model = model
        self.state = state
        self.dt = float(dt)
        from .launch import steps_per_launch as _spl

        spl = _spl(steps_per_launch, substeps, "Solver")
        if int(spl) < 1:
            raise ValueError(f"steps_per_launch must be >= 1, got {spl!r}")
        self.fused = int(spl)
        self.execution = execution
        self.gpu = bool(gpu)
        self.launches = {"serial": 0, "fused": 0}  # kernel launches of each kind so far
        self.builder = builder
        self.env = make_environment(builder, model, state, dt) if builder is not None else None
        self._build()

    @property
    def contacts(self):
        env = self.env
        return env.contacts if env is not None and env.has_contacts else None

    def _grow_grid(self, overflow: int) -> None:
        """A grid cell (bit 1 of ``overflow``) or a neighbour list (bit 2) overflowed, caught
        before any force used the lists: double what overflowed and recompile; the next step
        rebuilds. The rebuild and growth counters carry over."""
        from .environment.contacts import REBUILDS

        self.regrow(self.env.capacity * (2 if overflow & 1 else 1),
                    self.env.list_capacity * (2 if overflow & 2 else 1))
        self.env.grid_growths += 1

    def regrow(self, capacity: int, list_capacity: int, keep_counters: bool = True) -> None:
        """Rebuild the environment with these grid-cell and neighbour-list capacities."""
        from .environment import make_environment
        from .environment.contacts import REBUILDS

        grown = self.env.grid_growths if keep_counters else 0
        rebuilds = self.env.contacts.rebuilds if keep_counters else 0
        first = self.env.contacts.first_contact.to_numpy() if keep_counters else None
        self.env.destroy()
        self.env = make_environment(self.builder, self.model, self.state, self.dt, capacity=capacity,
                                    list_capacity=list_capacity)
        self.env.grid_growths = grown
        self.env.contacts.flags[REBUILDS] = rebuilds
        if first is not None:
            self.env.contacts.first_contact.from_numpy(first)
        self._tree.destroy()
        self._build()

    # ------------------------------------------------------------------ kernels
    def _build(self) -> None:
        M, S = self.model, self.state
        R = M.real
        n = M.n
        has_med = M.medium_damping > 0.0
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
        serial = self.execution == "serial"
        # Float constants live in a field of the model's precision: a Python float literal in a
        # kernel would be rounded to Taichi's default f32.
        fb = ti.FieldsBuilder()
        consts = ti.field(R)
        fb.dense(ti.i, 8).place(consts)
        self._tree = fb.finalize()
        self.consts = consts
        self._fill_consts()
        env = self.env
        has_env = env is not None and env.active
        has_contacts = has_env and env.has_contacts
        prestep = env_force = env_finish = None
        if has_env:
            # CPUs rebuild the contact lists serially (rare; no dispatch cost on every step)
            prestep, env_force, env_finish = env.make_funcs(serial_rebuild=not self.gpu)
        flags = env.contacts.flags if has_contacts else None
        from .environment.contacts import OVERFLOW

        mass_inv, mass_fixed = M.mass_inv, M.mass_fixed
        start, e_nbr, e_link, e_type = M.csr_start, M.entry_nbr, M.entry_link, M.entry_type
        e_rest, e_k, e_z = M.entry_rest, M.entry_k, M.entry_z
        c_kc, c_kr, c_dpeak, c_dbreak, c_dfree = (M.link_kc, M.link_kr, M.link_dpeak,
                                                   M.link_dbreak, M.link_dfree)
        lstate, lstep, lpos, lanc = S.link_state, S.link_break_step, S.link_break_pos, S.link_break_anchor
        dprev = S.entry_dprev
        A, U, D = S.anchor, S.offset, S.disp
        anchored = S.anchored
        blowup = S.blowup

        has_fat = M.has_fatigue
        if has_fat:
            from .fatigue import make_funcs as fatigue_funcs

            fat_tired, fat_carry, fat_update = fatigue_funcs(M, S)
        else:
            fat_tired = fat_carry = fat_update = None

        @ti.func
        def tired(l, bc):
            """The link's damage has reached 1 (always False without fatigue)."""
            out = False
            if ti.static(has_fat):
                out = fat_tired(l, bc)
            return out

        has_drive = M.has_drive
        motion_at = M.motions.make_func() if has_drive else None
        m_drive, m_origin = M.mass_drive, M.drive_origin

        @ti.func
        def driven(i):
            out = False
            if ti.static(has_drive):
                out = m_drive[i] >= 0
            return out

        @ti.func
        def drive_to(i, bn, step):
            """Put driven mass i at X0 + p(t(n+1)), D(n+1) = p(t(n+1)) - p(t(n)) (float64, then
            rounded once)."""
            if ti.static(has_drive):
                k = m_drive[i]
                p1 = motion_at(k, step + 1)
                p0 = motion_at(k, step)
                ai = ti.cast(A[i], ti.f64)
                U[bn, i] = ti.cast((m_origin[i] - ai) + p1, R)
                D[bn, i] = ti.cast(p1 - p0, R)

        @ti.func
        def link_scalar(e, t, d, dp, i, j, bc, bn, step, inv_T):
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
                        if d >= c_dfree[l] or tired(l, bc):
                            # Zone 4 reached (or worn out): latch for ever (both ends write the
                            # same values).
                            lstate[l] = 1
                            lstep[l] = step
                            lpos[l] = 0.5 * (U[bc, i] + U[bc, j])
                            lanc[l] = 0.5 * (A[i] + A[j])
                            if ti.static(has_fat):
                                fat_carry(l, bc, bn)
                        elif d >= c_dbreak[l]:
                            if ti.static(has_fat):
                                fat_update(l, d, d0, bc, bn)
                            fs = c_kr[l] * ti.min(d - c_dbreak[l], c_dfree[l] - d)
                        else:
                            if ti.static(has_fat):
                                fat_update(l, d, d0, bc, bn)
                            if d < d0:
                                fs = -c_kc[l] * (d - d0)
                            elif d < c_dpeak[l]:
                                fs = -e_k[e] * (d - d0)
                            else:
                                fs = -e_k[e] * (c_dpeak[l] - d0) * (c_dbreak[l] - d) / (
                                    c_dbreak[l] - c_dpeak[l])
                            if ti.static(has_damp):
                                fs -= e_z[e] * (d - dp) * inv_T
                    elif ti.static(has_fat):
                        fat_carry(l, bc, bn)  # broken before: the counter stays as it was
            return fs

        @ti.func
        def integrate(i, ai, ui, di, xi, f, bc, bn, step):
            """D(n+1) and X(n+1) of mobile mass i from its link force ``f`` (N) and the
            environment's, gravity and the medium."""
            cT2, cinvT = consts[1], consts[2]
            g_vec = ti.Vector([consts[3], consts[4], consts[5]])
            cmed = consts[6]
            fn = ti.cast(0.0, R)
            ft = f
            if ti.static(has_env):
                fe = env_force(i, xi, di, bc, step)
                ft += ti.Vector([fe[0], fe[1], fe[2]])
                fn = fe[3]
            acc = ft * mass_inv[i] + g_vec
            if ti.static(has_med):
                acc -= (cmed * cinvT * mass_inv[i]) * di
            dnew = di + cT2 * acc
            if ti.static(has_env):
                dnew = env_finish(i, ai + ui, dnew, fn, cT2, step)
            unew = ui + dnew
            U[bn, i] = unew
            D[bn, i] = dnew
            xnew = ai + unew
            if not (xnew.dot(xnew) < lim2):
                ti.atomic_min(blowup[None], ti.cast(step, ti.i64) * n + i)

        @ti.func
        def mass_step(i, bc, bn, step):
            """Step n+1 of mass i from step n (buffer bc) into buffer bn."""
            cT2, cinvT = consts[1], consts[2]
            ai = A[i]
            ui = U[bc, i]
            immobile = mass_fixed[i] != 0
            if ti.static(has_drive):
                immobile = immobile and m_drive[i] < 0
            if immobile:
                U[bn, i] = ui
                D[bn, i] = ti.Vector([0.0, 0.0, 0.0], dt=R)
            else:
                di = D[bc, i]
                xi = ai + ui
                f = ti.Vector([0.0, 0.0, 0.0], dt=R)
                if ti.static(has_links):
                    for e in range(start[i], start[i + 1]):
                        j = e_nbr[e]
                        dx = ui - U[bc, j]
                        if ti.static(anchored):
                            dx = (ai - A[j]) + dx  # per-mass anchors (shared ones cancel)
                        d = ti.sqrt(dx.dot(dx))
                        dp = ti.cast(0.0, R)
                        if ti.static(has_damp):
                            if e_z[e] != 0.0:
                                dp = dprev[e]  # this entry's length one step ago (same bits)
                                dprev[e] = d
                        t = single_code
                        if ti.static(not single_type):
                            t = e_type[e]
                        fs = link_scalar(e, t, d, dp, i, j, bc, bn, step, cinvT)
                        if d > 0.0:
                            f += (fs / d) * dx
                if ti.static(has_drive):
                    if driven(i):
                        # Its links were evaluated for their state only (cement latches,
                        # fatigue): its position is prescribed. The contact lists follow it.
                        drive_to(i, bn, step)
                        if ti.static(has_env):
                            env_finish(i, xi, D[bn, i], ti.cast(0.0, R), cT2, step)
                    else:
                        integrate(i, ai, ui, di, xi, f, bc, bn, step)
                else:
                    integrate(i, ai, ui, di, xi, f, bc, bn, step)

        @ti.func
        def halted():
            h = False
            if ti.static(has_contacts):
                h = flags[OVERFLOW] != 0
            return h

        @ti.kernel
        def init_dprev(bc: ti.i32):
            """Every damped entry's length at X(n-1) = X(n) - D(n) (after the host set the state)."""
            for i in range(n):
                for e in range(start[i], start[i + 1]):
                    if e_z[e] != 0.0:
                        j = e_nbr[e]
                        dx = (A[i] - A[j]) + ((U[bc, i] - D[bc, i]) - (U[bc, j] - D[bc, j]))
                        dprev[e] = ti.sqrt(dx.dot(dx))

        self._init_dprev = init_dprev if has_damp and has_links else None

        @ti.func
        def going(step):
            """No mass blew up before ``step`` (a blow-up stops every execution after its step)."""
            return blowup[None] >= ti.cast(step, ti.i64) * n

        if serial:
            @ti.kernel
            def advance_serial(b0: ti.i32, step0: ti.i32, nsteps: ti.i32) -> ti.i32:
                """Up to ``nsteps`` steps on one thread; returns the steps done (fewer after a
                blow-up or a grid overflow)."""
                s = 0
                while s < nsteps:
                    if not going(step0 + s):
                        break
                    bc = (b0 + s) % 2
                    bn = 1 - bc
                    if ti.static(has_env):
                        prestep(bc, True, s, step0 + s)
                    if halted():
                        break
                    for i in range(n):
                        mass_step(i, bc, bn, step0 + s)
                    s += 1
                return s

            self._advance = advance_serial
        else:
            fused = self.fused

            @ti.kernel
            def advance_fused(b0: ti.i32, step0: ti.i32, count: ti.i32) -> ti.i32:
                """``count`` (<= fused) steps, each a parallel loop; returns 1 when a grid overflow
                stopped it (the steps done are then in the grid's STEPS_DONE flag)."""
                for s in ti.static(range(fused)):
                    bc, bn = (b0 + s) % 2, (b0 + s + 1) % 2
                    if ti.static(has_env):
                        prestep(bc, s < count and going(step0 + s), s, step0 + s)
                    for i in range(n):
                        if s < count and not halted() and going(step0 + s):
                            mass_step(i, bc, bn, step0 + s)
                out = 0
                if ti.static(has_contacts):
                    out = flags[OVERFLOW]
                return out

            self._advance = advance_fused

    def _fill_consts(self) -> None:
        M, T = self.model, self.dt
        gx, gy, gz = (float(v) for v in M.gravity)
        rt = np.float32 if M.precision == "f32" else np.float64
        self.consts.from_numpy(np.array([T, T * T, 1.0 / T, gx, gy, gz, float(M.medium_damping), 0.0], dtype=rt))
        if M.motions is not None:  # motions are evaluated at step * dt
            M.motions.set_dt(T)

    @property
    def shape(self) -> tuple:
        """What this solver's fields and compiled kernels fit: its model's, state's and
        environment's shapes, the execution, steps per launch and the device."""
        env = self.env.shape if self.env is not None else None
        return (self.model.shape, self.state.anchors, env, self.execution, self.fused, self.gpu)

    def refill(self, builder, dt) -> None:
        """Serve another scene of the same shape with these kernels: the model and state have
        taken its values already; the constants and the environment take them here."""
        self.builder = builder
        self.dt = float(dt)
        self._fill_consts()
        if self.env is not None:
            self.env.refill(builder, dt)
        for k in self.launches:
            self.launches[k] = 0

    def destroy(self) -> None:
        """Free this solver's own fields (constants and environment); the model and state stay."""
        if self.env is not None:
            self.env.destroy()
        self._tree.destroy()

    # ------------------------------------------------------------------ stepping
    def _prepare(self) -> None:
        """Bring per-step caches up to date after the host wrote positions."""
        S = self.state
        if S.dirty:
            if self._init_dprev is not None:
                self._init_dprev(S.b_cur)
            if self.contacts is not None:
                self.contacts.request_rebuild()
            S.dirty = False

    def _launch(self, k: int) -> int:
        """One launch of at most ``k`` steps; returns the steps done (0 after a grid overflow,
        which grows the grid)."""
        S = self.state
        if self.execution == "serial":
            self.launches["serial"] += 1
            done = int(self._advance(S.b_cur, S.step, k))
            overflow = 0
            if done < k and int(S.blowup[None]) == NO_BLOWUP:
                from .environment.contacts import OVERFLOW
                overflow = int(self.contacts.flags[OVERFLOW])
        else:
            self.launches["fused"] += 1
            overflow = int(self._advance(S.b_cur, S.step, k))
            done = k
            if overflow:
                from .environment.contacts import STEPS_DONE
                done = int(self.contacts.flags[STEPS_DONE])
            code = int(S.blowup[None])
            if code != NO_BLOWUP:  # like the serial loop: stop after the step that blew up
                done = max(0, min(done, code // self.model.n - S.step + 1))
        S.cur = (S.cur + done) % 2
        S.step += done
        if overflow:
            self._grow_grid(overflow)
        return done

    def serial_chunk(self) -> int:
        """Steps per serial launch: about SERIAL_WORK link and mass evaluations (tens of ms), so
        Ctrl-C is seen between launches, at most SERIAL_CHUNK."""
        work = self.model.n_entries + self.model.n
        return int(max(16, min(SERIAL_CHUNK, SERIAL_WORK // max(1, work))))

    def compile(self) -> None:
        """Compile the step kernel without stepping: bring the damped lengths up to date (what the
        first step does anyway) and launch the kernel for zero steps, which does nothing but
        makes Taichi compile it (or load it from its offline cache). Then the first steps are
        timed as stepping, and a run's summary puts the compile where it belongs."""
        S = self.state
        self._prepare()
        self._advance(S.b_cur, S.step, 0)

    def compile_kernels(self) -> int:
        """Compile the step kernel (and the damped-length initialiser) by launching it once;
        advances the state by the steps taken (returned). For benchmarks that time stepping."""
        s0 = self.state.step
        self.advance(self.fused if self.execution == "parallel" else 1)
        return self.state.step - s0

    def advance(self, nsteps: int) -> None:
        """Advance ``nsteps`` steps. Positions stay on the device."""
        S = self.state
        self._prepare()
        chunk = self.serial_chunk() if self.execution == "serial" else self.fused
        done = 0
        while done < nsteps:
            done += self._launch(min(chunk, nsteps - done))
            if int(S.blowup[None]) != NO_BLOWUP:
                return
