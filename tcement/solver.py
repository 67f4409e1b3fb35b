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

from . import fieldtrees
from .model import Model, State
from .step_funcs import C_GRAVITY, C_INV_T, C_MEDIUM, C_T, C_T2, N_CONSTS, mass_step_func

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
        fieldtrees.release(self._tree, fieldtrees.nbytes_of(self))
        self._build()

    # ------------------------------------------------------------------ kernels
    def _build(self) -> None:
        """The constants field and the step kernel of this execution (serial or fused parallel),
        from the step's device funcs (:mod:`tcement.step_funcs`) and the environment's."""
        M, S = self.model, self.state
        n = M.n
        fb = ti.FieldsBuilder()
        consts = ti.field(M.real)
        fb.dense(ti.i, N_CONSTS).place(consts)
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

        start, e_nbr, e_z = M.csr_start, M.entry_nbr, M.entry_z
        dprev = S.entry_dprev
        A, U, D = S.anchor, S.offset, S.disp
        blowup = S.blowup
        has_damp, has_links = M.has_damping, M.link_capacity > 0
        mass_step = mass_step_func(M, S, consts, env_force, env_finish, POSITION_LIMIT)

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

        if self.execution == "serial":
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
        c = np.zeros(N_CONSTS)
        c[C_T], c[C_T2], c[C_INV_T] = T, T * T, 1.0 / T
        c[C_GRAVITY : C_GRAVITY + 3] = gx, gy, gz
        c[C_MEDIUM] = float(M.medium_damping)
        self.consts.from_numpy(c.astype(rt))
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
        fieldtrees.release(self._tree, fieldtrees.nbytes_of(self))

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
