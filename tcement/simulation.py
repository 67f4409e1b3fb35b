"""Simulation: the user-facing handle on a finalized scene (model + state + solver).

Everything returned to the user is a float64 numpy copy; SI units throughout.
"""

from __future__ import annotations

import numpy as np

from . import links as L
from . import runtime, stability
from .blowup import SimulationBlowUp
from .environment.contacts import ContactGrid
from .model import Model, State, field_layout
from .solver import Solver




def link_energies(table, positions: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
    """Elastic potential energy (J) of every link at ``positions`` (float64 numpy)."""
    if not table.count:
        return np.zeros(0)
    x = positions
    d = np.linalg.norm(x[table.pairs[:, 0]] - x[table.pairs[:, 1]], axis=1)
    e = np.zeros(table.count)
    for lt, s in L.by_type(table):  # each type's own law (tcement.links)
        e[s] = lt.params.law_energy(table, s, d[s], None if state is None else state[: table.count][s])
    return e


class Simulation:
    """A finalized scene. Build it with :meth:`tcement.SceneBuilder.finalize`."""

    def __init__(self, model: Model, state: State, solver: Solver, builder, dt: float, arch: str,
                 threads, report: stability.StabilityReport, execution: dict | None = None):
        self.model = model
        self.state = state
        self.solver = solver
        self.builder = builder
        self.dt = float(dt)
        self.arch = arch
        self.threads = threads
        self._report = report
        self._generation = runtime.generation()
        #: How the steps execute: mode ("serial"/"parallel"), the reason, and the timings when
        #: the choice was measured (see :mod:`tcement.execution`).
        self.execution = dict(execution or {"mode": solver.execution, "reason": "given", "threads": threads})

    # ------------------------------------------------------------------ construction
    @classmethod
    def stability_report(cls, builder) -> stability.StabilityReport:
        return stability.scene_report(builder)

    @classmethod
    def from_builder(cls, builder, dt, precision="f32", arch="cpu", threads=None, steps_per_launch=None,
                     check_stability=True, env_factory=None, execution="auto", anchors="shared", substeps=None):
        from .launch import steps_per_launch as _spl

        steps_per_launch = _spl(steps_per_launch, substeps, "Simulation.from_builder")
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise ValueError(f"dt must be a number of seconds, got {dt!r}") from None
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
        if precision not in ("f32", "f64"):
            raise ValueError(f"precision must be 'f32' or 'f64', got {precision!r}")
        from .model import ANCHORS

        if anchors not in ANCHORS:
            raise ValueError(f"anchors must be one of {ANCHORS}, got {anchors!r}")
        if builder.mass_count == 0:
            raise ValueError("the scene has no masses")
        report = cls.stability_report(builder)
        if check_stability and dt > report.dt_max:
            i = report.mass
            raise stability.UnstableTimeStep(
                f"time step {dt:.6g} s exceeds the stability bound {report.dt_max:.6g} s "
                f"(limiting mass {i}, m={builder.masses()[i]:.6g} kg, sum k={report.sum_k[i]:.6g} N/m, "
                f"sum z={report.sum_z[i]:.6g} N*s/m; "
                f"{stability.describe_mass_links(i, builder.link_table())}). "
                f"Use dt <= {report.dt_max:.6g} s."
            )
        from .execution import EXECUTIONS, choose

        if execution not in EXECUTIONS:
            raise ValueError(f"execution must be one of {EXECUTIONS}, got {execution!r}")
        runtime.ensure(arch, threads)
        info = choose(builder, precision, steps_per_launch, arch, threads, execution, anchors)
        model, state, solver, info = cls._acquire(builder, precision, anchors, dt, steps_per_launch, arch, threads,
                                                  execution,
                                                  info, builder.positions(), builder.velocities())
        return cls(model, state, solver, builder, dt, arch, threads, report, execution=info)

    @staticmethod
    def _acquire(builder, precision, anchors, dt, steps_per_launch, arch, threads, execution, info, positions,
                 velocities):
        """(model, state, solver, execution info) for ``builder``: the slot of a closed simulation
        of the same shape refilled with this scene's values when one waits (nothing to compile,
        see :mod:`tcement.slots`), else new ones, compiled now."""
        from . import slots
        from .execution import make_solver

        if info is not None:
            slot = slots.take(slots.shape_key(builder, precision, anchors, info["mode"], steps_per_launch,
                                              arch != "cpu"))
            if slot is not None:
                model, state, solver = slot
                model.refill(builder)
                state.reset(positions, velocities, dt)
                solver.refill(builder, dt)
                solver.compile()  # the damped lengths of the new state (the kernels are compiled)
                return model, state, solver, dict(info, kernels="reused")
        model = Model(builder, precision)
        state = State(model, positions, velocities, dt, anchors=anchors)
        solver, info = make_solver(model, state, dt, steps_per_launch, builder, arch=arch, threads=threads,
                                   execution=execution, info=info)
        solver.compile()
        return model, state, solver, dict(info, kernels="compiled")

    def _check_alive(self) -> None:
        if getattr(self, "_closed", False):
            raise RuntimeError("this simulation was closed: its fields may serve another scene now")
        if self._generation != runtime.generation():
            raise RuntimeError(
                "Taichi was re-initialised (another arch or thread count) after this simulation "
                "was built; its fields are gone. Build it again."
            )

    # ------------------------------------------------------------------ stepping
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self.state.step * self.dt

    @property
    def steps(self) -> int:
        return self.state.step

    def step(self, n: int = 1) -> "Simulation":
        """Advance ``n`` time steps. Raises :class:`SimulationBlowUp` on a non-finite state."""
        self._check_alive()
        n = int(n)
        if n < 0:
            raise ValueError(f"cannot step a negative number of steps ({n})")
        self.solver.advance(n)
        code = int(self.state.blowup[None])
        if code != np.iinfo(np.int64).max:
            step, mass = divmod(code, self.model.n)
            raise SimulationBlowUp(
                f"simulation blew up at step {step} (t={step * self.dt:.6g} s): mass {mass} "
                f"left the finite range (|x| > 1e6 m or NaN). Its "
                f"{stability.describe_mass_links(mass, self.model.links)}. Likely cause: a time step "
                f"too large for the stiffest link or contact (bound {self._report.dt_max:.4g} s, "
                f"dt {self.dt:.4g} s) or an unbounded external load."
            )
        return self

    # ------------------------------------------------------------------ snapshots
    #: Per-step fields of the contact grid that a snapshot carries (neighbour lists, grid, the
    #: positions at the last build, and its flags: rebuild due, rebuild count).
    ENV_STATE_FIELDS = ContactGrid.STATE_FIELDS
    ENV_STATE_COUNTERS = ("grid_growths",)

    def fingerprint(self) -> str:
        """A hash (hex) of what the dynamics depend on: the model's scene arrays (masses, fixed
        flags, atoms: :attr:`Model.NP_ARRAYS`), every link's dynamic columns (pair, type and
        parameters: :meth:`LinkTable.dynamic_columns`), the scene's constants (gravity, the
        medium: :attr:`Model.CONSTANTS`), with motions the driven masses and the motions, the
        environment's parameters (ground, foundations, contacts: ``Environment.dynamics_arrays``),
        and the precision, dt, steps per launch and anchors. Each comes from its declaration, so a
        new array, column or constant is hashed with no edit here. Two simulations with the same
        fingerprint step the same way from the same state."""
        import hashlib

        h = hashlib.sha256()
        model, t, m = self.model, self.model.links, self.model.np

        def add(a):
            a = np.ascontiguousarray(np.asarray(a))
            h.update(str(a.dtype).encode() + str(a.shape).encode())
            h.update(a.tobytes())

        def roles(role):
            return [m[name] for name, r in Model.NP_ARRAYS.items() if r == role]

        constants = [getattr(model, name) for name in Model.CONSTANTS]
        for a in (*roles("scene"), *(getattr(t, c) for c in t.dynamic_columns()),
                  *(np.asarray(c, np.float64) for c in constants if np.ndim(c))):
            add(a)
        if model.has_drive or model.motions is not None:  # only scenes with motions
            for a in roles("drive"):
                add(a)
            for mo in model.motions.motions:
                for leaf in mo.parts():
                    add(np.concatenate([leaf.row(), *(np.ravel(a) for a in leaf.samples())]))
        env = self.solver.env
        if env is not None and env.active:  # the ground, foundations and contacts
            for a in env.dynamics_arrays():
                add(a)
        settings = [model.precision, repr(self.dt), *(repr(c) for c in constants if not np.ndim(c)),
                    str(self.solver.fused), self.state.anchors]
        h.update("|".join(settings).encode())
        return h.hexdigest()

    def get_state(self) -> dict:
        """Every per-step quantity of the run as numpy arrays, in the model's own precision:
        the state's fields (:attr:`State.FIELDS`: anchors, offsets and displacements of the
        summed Verlet, the per-link latch, break step and break position, the damped links'
        previous lengths), which buffer holds step n, the step counter, the blow-up flag, and
        the collision grid and neighbour lists with their counters. :meth:`set_state` on a
        simulation built the same way (same :meth:`fingerprint`) continues bit for bit as if it
        had never stopped."""
        self._check_alive()
        S = self.state
        self.solver._prepare()  # entry_dprev and the contact lists current
        out = {"fingerprint": np.array(self.fingerprint()), "n": np.array(self.model.n),
               "nl": np.array(self.model.nl)}
        snap = S.trimmed(S.snapshot(), self.model.nl, self.model.n_entries)  # no rows of a reserve
        for k, v in snap.items():
            out[k] = np.array(v, dtype=np.int64) if k == "blowup" else np.asarray(v)
        env = self.solver.env
        if env is not None:
            out["env.capacity"] = np.array(env.capacity)
            out["env.list_capacity"] = np.array(env.list_capacity)
            grid = env.contacts
            if grid is not None:
                out.update({f"env.{k}": v for k, v in grid.snapshot().items()})
            for name in self.ENV_STATE_COUNTERS:
                out[f"env.{name}"] = np.array(int(getattr(env, name)))
        return out

    def set_state(self, snap: dict) -> None:
        """Restore a snapshot from :meth:`get_state` (see there). Raises ValueError when it was
        taken from another scene, precision or time step, or by another version of tcement."""
        self._check_alive()
        try:
            fp = str(np.asarray(snap["fingerprint"]))
        except KeyError:
            raise ValueError("not a tcement simulation snapshot (no fingerprint)") from None
        if fp != self.fingerprint():
            raise ValueError("the snapshot was taken from another scene (masses, links, precision or dt "
                             "differ), so it cannot continue this simulation")
        S = self.state
        env = self.solver.env
        has_env = "env.capacity" in snap
        if has_env != (env is not None):
            raise ValueError("the snapshot's environment (ground, contacts, anchors) does not match this scene")
        missing = [k for k in ("cur", "step", "blowup") + State.FIELDS if k not in snap]
        if missing:
            raise ValueError(f"the snapshot lacks {', '.join(missing)}: it was written by another version of "
                             "tcement")
        if env is not None:
            cap = int(snap["env.capacity"])
            lcap = int(snap.get("env.list_capacity", env.list_capacity))
            if (cap, lcap) != (env.capacity, env.list_capacity):  # the run had grown its grid: do the same
                self.solver.regrow(cap, lcap)
                env = self.solver.env

        def check(field, arr, name):
            arr = np.asarray(arr)
            shape, dtype = field_layout(field)
            if arr.shape != shape or arr.dtype != dtype:
                raise ValueError(f"snapshot field {name}: {arr.dtype}{list(arr.shape)} does not match "
                                 f"{dtype}{list(shape)}")

        own = S.padded({k: snap[k] for k in ("cur", "step", "blowup") + State.FIELDS}, self.model.nl,
                       self.model.n_entries)  # the rows of a reserve, as new
        for name in State.FIELDS:  # all checked before any is written
            check(getattr(S, name), own[name], name)
        S.restore(own)
        S.dirty = False  # entry_dprev and the contact grid come from the snapshot
        if env is not None:
            grid = env.contacts
            for name in self.ENV_STATE_FIELDS if grid is not None else ():
                if f"env.{name}" not in snap:
                    raise ValueError(f"the snapshot lacks env.{name}: it was written by another version of tcement")
                check(getattr(grid, name), snap[f"env.{name}"], f"env.{name}")
                getattr(grid, name).from_numpy(np.asarray(snap[f"env.{name}"]))
            for name in self.ENV_STATE_COUNTERS:
                setattr(env, name, int(snap[f"env.{name}"]))

    # ------------------------------------------------------------------ reading
    def visible_masses(self) -> np.ndarray:
        """Indices (sorted) of the masses that are drawn: all but the hidden ones (the ground's mass,
        1 m under its plane, and an invisible ceiling's); the pendulum's pivot and bob are in."""
        hidden = np.zeros(self.model.n, dtype=bool)
        for h in getattr(self.builder, "hidden_masses", None) or []:
            hidden[np.asarray(h, dtype=np.int64).reshape(-1)] = True
        return np.nonzero(~hidden)[0]

    def positions(self, visible_only: bool = False) -> np.ndarray:
        """X(n), (N, 3) float64 copy, m (every mass, as indexed by the builder). visible_only: only
        the rows of :meth:`visible_masses` (no hidden ground mass to skew a minimum)."""
        self._check_alive()
        x = self.state.positions()
        return x[self.visible_masses()] if visible_only else x

    def previous_positions(self, visible_only: bool = False) -> np.ndarray:
        """X(n-1), (N, 3) float64 copy, m; visible_only as :meth:`positions`."""
        self._check_alive()
        x = self.state.previous_positions()
        return x[self.visible_masses()] if visible_only else x

    def velocities(self, visible_only: bool = False) -> np.ndarray:
        """Backward-difference velocity ``(X(n) - X(n-1)) / T = D(n) / T``, (N, 3) float64, m/s;
        visible_only as :meth:`positions`."""
        self._check_alive()
        v = self.state.displacements() / self.dt
        return v[self.visible_masses()] if visible_only else v

    def set_velocities(self, v) -> None:
        """Set velocities (m/s) by moving X(n-1) = X(n) - v T. Fixed masses stay at rest."""
        self._check_alive()
        v = np.asarray(v, dtype=np.float64)
        if v.shape != (self.model.n, 3) or not np.all(np.isfinite(v)):
            raise ValueError(f"velocities must be a finite ({self.model.n}, 3) array")
        v = np.where(self.model.np["fixed"][:, None], 0.0, v)
        x = self.positions()
        self.state.set(x, x - v * self.dt)

    def set_positions(self, x, previous=None, keep_velocities: bool = True) -> None:
        """Move masses to ``x`` (m). ``previous`` sets X(n-1) explicitly; otherwise the current
        velocities are kept (``keep_velocities``) or zeroed."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.model.n, 3) or not np.all(np.isfinite(x)):
            raise ValueError(f"positions must be a finite ({self.model.n}, 3) array")
        if previous is not None:
            xp = np.asarray(previous, dtype=np.float64)
            if xp.shape != x.shape or not np.all(np.isfinite(xp)):
                raise ValueError(f"previous positions must be a finite ({self.model.n}, 3) array")
        else:
            v = self.velocities() if keep_velocities else np.zeros_like(x)
            xp = x - v * self.dt
        self.state.set(x, xp)

    def link_states(self) -> np.ndarray:
        """Per-link state (0 intact, 1 broken), int array."""
        return self.state.link_states(self.model.nl)

    def energy(self) -> dict:
        """Energies in J. ``kinetic`` uses the backward-difference (half-step) velocity; every
        potential term is the mean of its values at X(n) and X(n-1), the pairing that makes the
        sum oscillate only at O((w T)^2) around a conserved value (exactly conserved for a linear
        spring: (U(x_n) + U(x_n-1))/2 = k x_n x_n-1/2 + k (T v)^2/4). Returns kinetic,
        potential, total and the parts: links, gravity and the environment's terms."""
        x = self.positions()
        xp = self.previous_positions()
        v = self.velocities()
        m = self.model.np["mass"]
        mobile = ~self.model.np["fixed"]
        kin = 0.5 * float(np.sum(m[mobile] * np.einsum("ij,ij->i", v[mobile], v[mobile])))
        states = self.link_states()
        env = self.solver.env

        def pot(xx):
            return {"links": float(np.sum(link_energies(self.model.links, xx, states))),
                    "gravity": -float(np.sum(m[mobile] * (xx[mobile] @ self.model.gravity)))}

        a, b = pot(x), pot(xp)
        if env is not None and env.active:
            ea, eb = env.energies_both(x, xp, self.time, self.time - self.dt)
            a.update(ea)
            b.update(eb)
        out = {"kinetic": kin}
        out.update({k: 0.5 * (a[k] + b[k]) for k in a})
        out["potential"] = sum(v_ for k_, v_ in out.items() if k_ != "kinetic")
        out["total"] = kin + out["potential"]
        return out

    # ------------------------------------------------------------------ cement & fracture
    def cement(self, params, contact_distance: float, atoms=None, atom_pairs=None, regions=(),
               level: int = 1, between: str = "atoms", check_stability: bool = True) -> np.ndarray:
        """The instantaneous cement set on the running simulation, between two steps, at the
        current (settled) positions: same arguments as :meth:`SceneBuilder.cement`. The state
        (X(n), X(n-1), step, link states) carries over bit for bit. Returns the new link ids.
        ``check_stability=False`` accepts a cement too stiff for the current dt."""
        from .cement import add_cement

        self._check_alive()
        b = self.builder
        x, xp = self.positions(), self.previous_positions()
        nl_old = self.model.nl
        saved = {k: list(v) for k, v in b._links.items()}
        saved_nl = b._nl
        b._pos = [x.copy()]
        b._vel = [(x - xp) / self.dt]
        grid = self.solver.contacts
        if grid is not None:  # the rebuilt scene keeps this grid's box while it holds the masses
            b.contact_grid_box = (np.array(grid.origin, np.float64), np.array(grid.dims, np.int64), float(grid.cell))
        new = add_cement(b, params, contact_distance, positions=x, atoms=atoms, atom_pairs=atom_pairs,
                         regions=regions, level=level, between=between)
        report = self.stability_report(b)
        if check_stability and self.dt > report.dt_max:
            b._links, b._nl = saved, saved_nl
            raise stability.UnstableTimeStep(
                f"cementing would make the time step {self.dt:.6g} s unstable (bound "
                f"{report.dt_max:.6g} s at mass {report.mass}); use softer cement or a smaller dt")
        old = self.state.snapshot()
        had_fatigue = self.model.has_fatigue
        steps_per_launch = self.solver.fused
        precision, anchors = self.model.precision, self.state.anchors
        from . import slots

        # the old fields wait for a scene of their shape (the next cell's construction stage)
        slots.give(self.model, self.state, self.solver)
        info = dict(self.execution)
        self.model, self.state, self.solver, info = self._acquire(
            b, precision, anchors, self.dt, steps_per_launch, self.arch, self.threads, info["mode"], info, x,
            np.zeros_like(x))
        self.execution = info
        self.state.set(x, xp)
        snap = self.state.snapshot()
        snap.update(step=old["step"], blowup=old["blowup"])
        for name in State.LINK_FIELDS:  # the old links keep their state; new ones start intact
            snap[name][:nl_old] = old[name][:nl_old]
        if had_fatigue and self.model.has_fatigue:
            ob, nb = int(old["cur"]) % 2, int(snap["cur"]) % 2
            for name in State.LINK_BUFFERED_FIELDS:  # the fatigue counters of the old links, both buffers
                snap[name][nb, :nl_old] = old[name][ob, :nl_old]  # (step n's buffer to step n's)
                snap[name][1 - nb, :nl_old] = old[name][1 - ob, :nl_old]
        self.state.restore(snap)
        self.state.dirty = True  # the damped lengths and the contact lists of these positions
        self._report = report
        return new

    def damages(self) -> np.ndarray:
        """Fatigue damage of every link in [0, 1] (float64; 0 for links without fatigue, and
        every link when the scene has none): 1 for a link that broke by fatigue."""
        self._check_alive()
        return self.state.damages(self.model.nl)

    def cement_mask(self) -> np.ndarray:
        """Boolean mask of the cement links among all links."""
        return self.model.links.type == L.CEMENT

    def broken_links(self) -> int:
        """Number of cement links broken so far (latched, never to cohere again)."""
        return int(np.count_nonzero(self.link_states()[self.cement_mask()]))

    def support_atoms(self) -> set:
        """Atoms left out of fragments: environment parts and atoms whose masses are all fixed."""
        atom = self.model.np["atom"]
        fixed = self.model.np["fixed"]
        out = set(self.builder.environment_atoms)
        mobile_atoms = set(np.unique(atom[~fixed]).tolist())
        out |= set(np.unique(atom).tolist()) - mobile_atoms
        return out

    def fragments(self) -> list:
        """Fragments: lists of atom ids connected by intact cement (supports excluded)."""
        from .cement import fragments

        cem = self.cement_mask()
        intact = self.link_states()[cem] == 0
        return fragments(self.model.np["atom"], self.model.links.pairs[cem], intact, self.support_atoms())

    def attached_to_supports(self) -> list:
        """Atom ids connected (over intact cement) to a fixed support such as the ceiling."""
        from .cement import connected_components

        atom = self.model.np["atom"]
        cem = self.cement_mask()
        intact = self.link_states()[cem] == 0
        pairs = atom[self.model.links.pairs[cem][intact]]
        n = int(atom.max()) + 1
        lab = connected_components(n, pairs)
        env = set(self.builder.environment_atoms)
        sup = self.support_atoms() - env
        roots = {int(lab[a]) for a in sup}
        return sorted(int(a) for a in np.unique(atom) if int(lab[a]) in roots and a not in sup and a not in env)

    def break_log(self) -> list:
        """Every cement break so far: dicts with step, t (s), link, mass_i, mass_j, level,
        x, y, z (m, midpoint of the two masses when the link broke) and cause ("overload": it
        reached its free zone; "fatigue": its damage reached 1), sorted by step."""
        nl = self.model.nl
        tired = self.damages() >= 1.0
        step = self.state.break_steps(nl)
        pos = self.state.break_positions(nl)
        sel = np.nonzero(step >= 0)[0]
        sel = sel[np.lexsort((sel, step[sel]))]
        t = self.model.links
        return [{"step": int(step[l]), "t": float(step[l]) * self.dt, "link": int(l),
                 "mass_i": int(t.pairs[l, 0]), "mass_j": int(t.pairs[l, 1]), "level": int(t.level[l]),
                 "x": float(pos[l, 0]), "y": float(pos[l, 1]), "z": float(pos[l, 2]),
                 "cause": "fatigue" if tired[l] else "overload"} for l in sel]

    def stats(self) -> dict:
        """Solver counters: contact grid rebuilds and grid growths (cell overflows)."""
        env = self.solver.env
        if env is None or not env.has_contacts:
            return {"grid_rebuilds": 0, "grid_growths": 0}
        return {"grid_rebuilds": env.contacts.rebuilds, "grid_growths": env.grid_growths}

    def first_big_contact_step(self):
        """The first step at which a big contact mass (radius over 1.5x the default, such as the
        pendulum's bob) touched a mass of another atom, recorded on the device; None if never,
        or when the scene has no contacts."""
        env = self.solver.env
        if env is None or not env.has_contacts:
            return None
        return env.contacts.first_big_contact_step()

    def is_big_contact_mass(self, i: int) -> bool:
        """Whether mass ``i`` is checked against every mass each step (and so watched for its
        first contact by :meth:`first_big_contact_step`)."""
        env = self.solver.env
        return bool(env is not None and env.has_contacts and int(i) in set(env.contacts.big_np.tolist()))

    def max_stable_dt(self) -> float:
        """The stability bound on T (s) of docs/physics.md (stability bound) for this scene."""
        return self._report.dt_max

    def view(self, **options) -> int:
        """Watch this simulation live in a window until it is closed (blocking; keys SPACE . R + - L O
        C S V F H ESC, mouse orbit / pan / zoom). Options: :func:`tcement.view.view`. For a window a
        script updates after its own steps, use ``tcement.viewer(sim)``."""
        from .view.live import view

        return view(self, **options)

    @property
    def mass_count(self) -> int:
        return self.model.n

    @property
    def link_count(self) -> int:
        return self.model.nl

    def close(self) -> None:
        """Done with this simulation: its fields and compiled kernels wait for the next scene of
        the same shape in this process (:mod:`tcement.slots`), which then compiles nothing; the
        simulation itself can no longer be used."""
        if getattr(self, "_closed", False):
            return
        self._closed = True
        if self._generation == runtime.generation():
            from . import slots

            slots.give(self.model, self.state, self.solver)
