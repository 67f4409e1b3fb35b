"""Environment interactions of every mass, assembled only when a scene has them: the ground
plane with dry friction and the foundation springs (:mod:`.ground`), and contacts between atoms
on a device-side grid (:mod:`.contacts`). Their parameters (:mod:`.params`) import without
Taichi, so validating a config does not start it."""

import numpy as np

from .params import KISSING, MAX_NEIGHBOURS, Collisions, DryFriction, Ground  # noqa: F401


class Environment:
    """Device side of the environment of one model: the supports (ground, friction, foundation
    springs) and the contact grid, and the Taichi funcs the solver calls for each mass."""

    def __init__(self, builder, model, state, dt, capacity=None, list_capacity=None):
        from .contacts import ContactGrid
        from .ground import Supports

        self.builder = builder
        self.model = model
        c = builder.collisions
        self.supports = Supports(builder, model, dt, c.radius if c is not None else 0.0)
        self.contacts = ContactGrid(builder, model, state, dt, capacity, list_capacity) if c is not None else None
        self.has_contacts = self.contacts is not None
        self.active = self.supports.active or self.has_contacts
        self.capacity = self.contacts.capacity if self.has_contacts else 1
        self.list_capacity = self.contacts.list_capacity if self.has_contacts else 1
        self.grid_growths = 0

    @staticmethod
    def shape_of(builder, has_cement: bool, capacity=None, list_capacity=None):
        """What the environment's fields and compiled-in parts depend on (None: no environment)."""
        from .contacts import ContactGrid
        from .ground import Supports

        if not needed(builder):
            return None
        grid = (ContactGrid.shape_of(builder, has_cement, capacity, list_capacity)
                if builder.collisions is not None else None)
        return (Supports.shape_of(builder), grid)

    @property
    def shape(self):
        s = self.supports
        return ((s.has_ground, s.has_friction, s.has_anchor), self.contacts.shape if self.has_contacts else None)

    def refill(self, builder, dt) -> None:
        """This scene's values (of the same :meth:`shape_of`) into the fields; the grid as new."""
        self.builder = builder
        c = builder.collisions
        self.supports.refill(builder, dt, c.radius if c is not None else 0.0)
        if self.contacts is not None:
            self.contacts.refill(builder, dt)
        self.grid_growths = 0

    def destroy(self):
        self.supports.destroy()
        if self.contacts is not None:
            self.contacts.destroy()

    def make_funcs(self, serial_rebuild: bool):
        """(prestep, env_force, env_finish) Taichi funcs for the solver:

        ``prestep(bc, active, sidx, step)`` before the forces of step ``step`` (``active``: it
        runs; ``sidx`` its index in the launch): where a shaking ground is this step, and the
        contact lists' rebuild when one is due;
        ``env_force(i, xi, di, bc, step) -> (fx, fy, fz, f_normal)`` N on mass i from its X(n)
        and D(n) = X(n) - X(n-1);
        ``env_finish(i, xi, dnew, fn, T2, step) -> dnew``: dry friction on the predicted
        displacement D(n+1), and the check (on X(n+1) = xi + dnew) that triggers the next
        rebuild. ``step`` is n (a shaking ground moves with it)."""
        import taichi as ti

        R = self.model.real
        sup_force, friction = self.supports.make_funcs()
        has_sup = self.supports.active
        has_contacts = self.has_contacts
        if has_contacts:
            rebuild, contact_force, check_moved = self.contacts.make_funcs(serial_rebuild)
        else:
            rebuild = contact_force = check_moved = None

        shaken = self.supports.shaker >= 0
        shake_update = self.supports.make_shaker_update() if shaken else None

        @ti.func
        def prestep(bc, active, sidx, step):
            if ti.static(shaken):
                if active:
                    shake_update(step)
            if ti.static(has_contacts):
                rebuild(bc, active, sidx)

        @ti.func
        def env_force(i, xi, di, bc, step):
            out = ti.Vector([0.0, 0.0, 0.0, 0.0], dt=R)
            if ti.static(has_sup):
                out = sup_force(i, xi, di, step)
            if ti.static(has_contacts):
                fc = contact_force(i, di, bc, step)
                out += ti.Vector([fc[0], fc[1], fc[2], 0.0])
            return out

        @ti.func
        def env_finish(i, xi, dnew, fn, T2, step):
            out = friction(i, dnew, fn, T2, step)
            if ti.static(has_contacts):
                check_moved(i, xi + out)
            return out

        return prestep, env_force, env_finish

    def dynamics_arrays(self) -> list:
        """The numpy arrays the environment's forces depend on (its parts' ``dynamics_np``), for
        ``Simulation.fingerprint``."""
        out = list(self.supports.dynamics_np) if self.supports.active else []
        if self.has_contacts:
            out += list(self.contacts.dynamics_np)
        return out

    def energies(self, x, v=None, t: float = 0.0) -> dict:
        """Potential energies (J) of the environment at positions ``x`` (numpy) and time ``t``
        (s: where a shaking ground is)."""
        out = self.supports.energies(x, t)
        if self.has_contacts:
            out["contacts"] = float(self.contacts.energy(x))
        return out

    def energies_both(self, x, xp, t: float, tp: float) -> tuple:
        """:meth:`energies` at ``x``, time ``t`` and at the previous positions ``xp``, time
        ``tp``: the same two dicts, with one search for the contacts of both."""
        a, b = self.supports.energies(x, t), self.supports.energies(xp, tp)
        if self.has_contacts:
            ea, eb = self.contacts.energy_both(x, xp)
            a["contacts"], b["contacts"] = float(ea), float(eb)
        return a, b


def contact_pairs_numpy(env, x):
    """Contact pairs (i<j) of ``env`` at ``x`` (numpy; see ContactGrid.pairs_numpy)."""
    if not env.has_contacts:
        return np.zeros((0, 2), np.int64)
    return env.contacts.pairs_numpy(x)


def contact_energy(env, x) -> float:
    return env.contacts.energy(x) if env.has_contacts else 0.0


def needed(builder) -> bool:
    """Whether the scene has a ground, contacts or foundation springs."""
    has_springs = any(k is not None for _, k, _ in builder.fastened)
    return not (builder.ground is None and builder.collisions is None and not has_springs)


def make_environment(builder, model, state, dt, capacity=None, list_capacity=None):
    """Return the device environment for the solver, or None when the scene has none."""
    if not needed(builder):
        return None
    return Environment(builder, model, state, dt, capacity=capacity, list_capacity=list_capacity)
