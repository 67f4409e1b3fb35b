"""Ground plane, dry friction and foundation springs: what holds objects up from below.

Ground (Luciani & Godard 1997, section 4.2): one fixed mass underneath, in practice the plane
``z = height``. A mass whose height above the plane is below its radius is pushed up by a
visco-elastic bumper ``f_n = max(0, -k h - z v_z)`` (h < 0 the penetration). Dry friction acts
in the plane: the tangential force needed to stop the mass within the step is applied when it
stays under ``static * f_n`` (sticking, no creep at all); otherwise the mass slides with
``kinetic * f_n`` against its motion. Foundations fastened with a stiffness are visco-elastic
springs from each mass to the point where it was fastened.

A shaking table (``SceneBuilder.shake``) moves the plane and the springs' ground ends by the
shaker's displacement ``p(t)``: the bumper acts on the height above the moved plane and on the
vertical velocity relative to it, friction on the tangential displacement relative to the
ground's own displacement over the step, the springs on the stretch and velocity relative to
their moved ends.
"""

import numpy as np
import taichi as ti

from .. import fieldtrees
from .params import DryFriction, Ground  # noqa: F401  (re-exported)

# Slots of Supports.params (the model's real type), written by refill.
P_HEIGHT = 0  # the ground plane's height, m
P_STIFFNESS = 1  # the bumper's stiffness, N/m
P_DAMPING = 2  # the bumper's damping, N s/m
P_MU_STATIC = 3  # static friction coefficient
P_MU_KINETIC = 4  # kinetic friction coefficient
P_INV_DT = 5  # 1 / dt, 1/s
N_PARAMS = 8


def _field(fb, dtype, n, vec=0):
    f = ti.Vector.field(vec, dtype=dtype) if vec else ti.field(dtype=dtype)
    fb.dense(ti.i, max(int(n), 1)).place(f)
    return f


class Supports:
    """Device side of the ground bumper, its dry friction and the foundation springs."""

    def __init__(self, builder, model, dt, default_radius: float):
        n = model.n
        R = model.real
        self.model = model
        self.has_ground, self.has_friction, self.has_anchor = Supports.shape_of(builder)
        self.active = self.has_ground or self.has_anchor
        #: index of the shaker in the model's motion table (-1: the ground stands still)
        self.shaker = model.shaker_index if (self.active and builder.shaker is not None) else -1
        fb = ti.FieldsBuilder()
        self.ground_radius = _field(fb, R, n if self.has_ground else 1)
        m = n if self.has_anchor else 1
        self.anchor_k = _field(fb, R, m)
        self.anchor_z = _field(fb, R, m)
        self.anchor_pos = _field(fb, R, m, 3)
        self.params = _field(fb, R, N_PARAMS)  # slots P_*
        # a shaking ground this step (written once a step by make_shaker_update): p(t(n)),
        # p(t(n)) - p(t(n-1)) and p(t(n+1)) - p(t(n)), m
        self.shake_now = _field(fb, R, 3, 3)
        self._tree = fb.finalize()
        self._upload = None
        self.refill(builder, dt, default_radius)

    @staticmethod
    def shape_of(builder) -> tuple:
        """(ground, dry friction, foundation springs): the parts compiled into the step kernel."""
        g = builder.ground
        return (g is not None, bool(g is not None and g.friction is not None and g.friction.static > 0),
                any(k is not None for _, k, _ in builder.fastened))

    def refill(self, builder, dt, default_radius: float) -> None:
        """Write this scene's values (of the same :meth:`shape_of`) into the fields, in one kernel."""
        if Supports.shape_of(builder) != (self.has_ground, self.has_friction, self.has_anchor):
            raise ValueError("refill: the scene's ground and foundations differ from these")
        self.builder = builder
        g = builder.ground
        n = self.model.n
        radius = builder.radii(default_radius)
        self.ground_radius_np = np.zeros(n)
        if g is not None:
            self.ground_radius_np = radius.copy() if g.radius is None else np.full(n, g.radius)
        per_mass = np.zeros((max(n, 1), 6))
        per_mass[:n, 0] = self.ground_radius_np
        if self.has_anchor:
            ak, az, ap = np.zeros(n), np.zeros(n), np.zeros((n, 3))
            pos = builder.positions()
            for ids, k, z in builder.fastened:
                if k is not None:
                    ak[ids] = k
                    az[ids] = z
                    ap[ids] = pos[ids]
            per_mass[:n, 1], per_mass[:n, 2], per_mass[:n, 3:6] = ak, az, ap
            self.anchor_np = (ak, az, ap)
        p = np.zeros(N_PARAMS)
        if g is not None:
            p[P_HEIGHT], p[P_STIFFNESS], p[P_DAMPING] = g.height, g.stiffness, g.damping
            if g.friction is not None:
                p[P_MU_STATIC], p[P_MU_KINETIC] = g.friction.static, g.friction.kinetic
        p[P_INV_DT] = 1.0 / dt
        #: what the step's ground and foundation forces depend on (``Simulation.fingerprint``):
        #: the per-mass ground radius, foundation stiffness, damping and point, and the parameters
        self.dynamics_np = (per_mass[:n].copy(), p.copy())
        rt = np.float32 if self.model.precision == "f32" else np.float64
        if self._upload is None:
            self._upload = self._make_upload()
        self._upload(per_mass.astype(rt), p.astype(rt))

    def _make_upload(self):
        n = self.model.n
        has_ground, has_anchor = self.has_ground, self.has_anchor
        gradius, ak, az, apos, params = self.ground_radius, self.anchor_k, self.anchor_z, self.anchor_pos, self.params

        @ti.kernel
        def upload(per_mass: ti.types.ndarray(), p: ti.types.ndarray()):
            for i in range(ti.max(n, N_PARAMS)):
                if i < n:
                    if ti.static(has_ground):
                        gradius[i] = per_mass[i, 0]
                    if ti.static(has_anchor):
                        ak[i] = per_mass[i, 1]
                        az[i] = per_mass[i, 2]
                        apos[i] = ti.Vector([per_mass[i, 3], per_mass[i, 4], per_mass[i, 5]])
                if i < N_PARAMS:
                    params[i] = p[i]

        return upload

    def destroy(self):
        if self._tree is not None:
            fieldtrees.release(self._tree, fieldtrees.nbytes_of(self))
            self._tree = None

    def make_funcs(self):
        """(force, friction) Taichi funcs: ``force(i, xi, di, step) -> (fx, fy, fz, f_normal)`` N
        from X(n) and D(n) = X(n) - X(n-1) of mass i at step n, and ``friction(i, dnew, fn, T2,
        step) -> dnew`` with the friction applied to the predicted displacement D(n+1)."""
        R = self.model.real
        params, gradius = self.params, self.ground_radius
        ak, az, apos = self.anchor_k, self.anchor_z, self.anchor_pos
        has_ground, has_friction, has_anchor = self.has_ground, self.has_friction, self.has_anchor
        mass_inv = self.model.mass_inv
        shaken = self.shaker >= 0

        shake_now = self.shake_now

        @ti.func
        def force(i, xi, di, step):
            f = ti.Vector([0.0, 0.0, 0.0], dt=R)
            fn = ti.cast(0.0, R)
            inv_t = params[P_INV_DT]
            pg = shake_now[0]  # the ground's displacement at step n and over the last step
            dg = shake_now[1]
            if ti.static(has_ground):
                h = xi[2] - (params[P_HEIGHT] + gradius[i])
                if ti.static(shaken):
                    h -= pg[2]
                if h < 0.0:
                    vz = di[2] * inv_t
                    if ti.static(shaken):
                        vz = (di[2] - dg[2]) * inv_t
                    fn = ti.max(-params[P_STIFFNESS] * h - params[P_DAMPING] * vz, 0.0)
                    f[2] += fn
            if ti.static(has_anchor):
                if ti.static(shaken):
                    f += -ak[i] * (xi - (apos[i] + pg)) - az[i] * (di - dg) * inv_t
                else:
                    f += -ak[i] * (xi - apos[i]) - az[i] * di * inv_t
            return ti.Vector([f[0], f[1], f[2], fn])

        @ti.func
        def friction(i, dnew, fn, T2, step):
            out = dnew
            if ti.static(has_friction):
                if fn > 0.0:
                    gx = ti.cast(0.0, R)
                    gy = ti.cast(0.0, R)
                    if ti.static(shaken):
                        dg = shake_now[2]  # the ground's displacement over this step
                        gx, gy = dg[0], dg[1]
                    tx = dnew[0] - gx
                    ty = dnew[1] - gy
                    tn = ti.sqrt(tx * tx + ty * ty)
                    need = tn / (T2 * mass_inv[i])  # tangential force that stops it this step
                    if need <= params[P_MU_STATIC] * fn:
                        out[0] = gx
                        out[1] = gy
                    else:
                        s = params[P_MU_KINETIC] * fn * mass_inv[i] * T2 / tn
                        out[0] = dnew[0] - s * tx
                        out[1] = dnew[1] - s * ty
            return out

        return force, friction

    def make_shaker_update(self):
        """``update(step)``: where the shaking ground is at step n (once a step, before the
        forces; every mass's bumper, friction and springs read it)."""
        R = self.model.real
        ks = self.shaker
        motion_at = self.model.motions.make_func()
        shake_now = self.shake_now

        @ti.func
        def update(step):
            p0 = motion_at(ks, step - 1)
            p1 = motion_at(ks, step)
            p2 = motion_at(ks, step + 1)
            shake_now[0] = ti.cast(p1, R)
            shake_now[1] = ti.cast(p1 - p0, R)
            shake_now[2] = ti.cast(p2 - p1, R)

        return update

    def energies(self, x, t: float = 0.0) -> dict:
        """Potential energies (J) of the ground bumper and the foundation springs at ``x``, time
        ``t`` (s)."""
        out = {}
        fixed = self.model.np["fixed"]
        pg = np.zeros(3)
        if self.shaker >= 0:
            pg = self.model.motions.displacement(self.shaker, t)
        if self.has_ground:
            g = self.builder.ground
            h = x[:, 2] - (g.height + pg[2] + self.ground_radius_np)
            pen = np.where((h < 0) & ~fixed, h, 0.0)
            out["ground"] = 0.5 * g.stiffness * float(np.sum(pen ** 2))
        if self.has_anchor:
            ak, az, ap = self.anchor_np
            out["foundations"] = 0.5 * float(np.sum(ak * np.sum((x - (ap + pg)) ** 2, axis=1)))
        return out
