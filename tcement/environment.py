"""Environment interactions of every mass: ground bumper and dry friction, foundations, and
contacts between atoms found on a dense uniform grid. Assembled only when a scene has them.

Ground (Luciani & Godard 1997, section 4.2): one fixed mass underneath; in practice the plane
``z = height``. A mass whose height above the plane is below its radius is pushed up by a
visco-elastic bumper ``f_n = max(0, -k h - z v_z)`` (h < 0 the penetration). Dry friction acts
in the plane: the tangential force needed to stop the mass within the step is applied when it
stays under ``static * f_n`` (sticking, no creep at all); otherwise the mass slides with
``kinetic * f_n`` against its motion.

Contacts: masses of different atoms closer than the sum of their radii repel through a
visco-elastic buffer. Each mass gathers its contacts itself from the 27 grid cells around the
cell it was binned in, in a fixed order (cells' entries are sorted by mass index), so the sum
is deterministic. The grid is rebuilt when a mass may have moved more than half the skin
since the last build; a cell overflow grows the grid before any contact is computed. Masses
outside the grid box go to the border cells (correct, only slower). Pairs joined by an intact
cement link are skipped: the cement's own zone 1 repels them.
"""


from dataclasses import dataclass

import numpy as np
import taichi as ti

from . import links as L
from .model import fill_field

MAX_NEIGHBOURS = 32  # initial length of a mass's neighbour list (grows on overflow)
KISSING = 12  # worst-case simultaneous contacts per mass counted in the stability bound


@dataclass(frozen=True)
class DryFriction:
    """Dry friction coefficients (dimensionless): stick below ``static`` * N, slide with ``kinetic`` * N."""

    static: float = 0.6
    kinetic: float = 0.5

    def __post_init__(self):
        for name in ("static", "kinetic"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise ValueError(f"DryFriction.{name} must be a finite number >= 0, got {v!r}")
        if self.kinetic > self.static:
            raise ValueError(f"DryFriction: kinetic ({self.kinetic}) must not exceed static ({self.static})")


class Ground:
    """Ground plane parameters: height m, stiffness N/m, damping N*s/m, friction, radius m."""

    def __init__(self, height=0.0, stiffness=1e4, damping=1.0, friction=None, radius=None):
        for name, v in (("height", height), ("stiffness", stiffness), ("damping", damping)):
            if not isinstance(v, (int, float)) or not np.isfinite(v):
                raise ValueError(f"ground {name} must be a finite number, got {v!r}")
        if stiffness <= 0 or damping < 0:
            raise ValueError(f"ground stiffness must be > 0 and damping >= 0, got {stiffness!r}, {damping!r}")
        if friction is not None and not isinstance(friction, DryFriction):
            raise ValueError("ground friction must be tc.DryFriction(...) or None")
        if radius is not None and (not np.isfinite(radius) or radius < 0):
            raise ValueError(f"ground radius must be >= 0 m, got {radius!r}")
        self.height = float(height)
        self.stiffness = float(stiffness)
        self.damping = float(damping)
        self.friction = friction
        self.radius = radius
        self.mass_id = -1

    def stiffness_bound(self, builder):
        n = builder.mass_count
        return np.full(n, self.stiffness), np.full(n, self.damping)


class Collisions:
    """Contact parameters: a (visco-elastic) buffer law, default radius m, skin m, capacity."""

    def __init__(self, params, radius=None, skin=None, cell_capacity=32, broad_phase="grid"):
        if broad_phase not in ("grid", "brute"):
            raise ValueError(f"broad_phase must be 'grid' or 'brute' (O(N^2), for tests), got {broad_phase!r}")
        self.broad_phase = broad_phase
        self.params = params
        self.stiffness = float(np.asarray(params.stiffness))
        self.damping = float(np.asarray(getattr(params, "damping", 0.0)))
        r = 0.5 * float(np.asarray(params.threshold)) if radius is None else float(radius)
        if not np.isfinite(r) or r <= 0:
            raise ValueError(f"collision radius must be > 0 m, got {radius!r}")
        self.radius = r
        self.skin = r if skin is None else float(skin)
        if not np.isfinite(self.skin) or self.skin <= 0:
            raise ValueError(f"collision skin must be > 0 m, got {skin!r}")
        if int(cell_capacity) < 4:
            raise ValueError("cell_capacity must be >= 4")
        self.cell_capacity = int(cell_capacity)

    def stiffness_bound(self, builder):
        n = builder.mass_count
        return np.full(n, KISSING * self.stiffness), np.full(n, KISSING * self.damping)


def _field(fb, dtype, n, vec=0):
    f = ti.Vector.field(vec, dtype=dtype) if vec else ti.field(dtype=dtype)
    fb.dense(ti.i, max(int(n), 1)).place(f)
    return f


class Environment:
    """Device side of ground, foundations and contacts for one model (fields + grid kernels)."""

    def __init__(self, builder, model, state, dt, capacity=None):
        self.builder = builder
        self.model = model
        self.state = state
        self.dt = dt
        g = builder.ground
        c = builder.collisions
        n = model.n
        self.has_ground = g is not None
        self.has_friction = bool(g is not None and g.friction is not None and g.friction.static > 0)
        self.has_contacts = c is not None
        springs = [(ids, k, z) for ids, k, z in builder.fastened if k is not None]
        self.has_anchor = bool(springs)
        self.active = self.has_ground or self.has_contacts or self.has_anchor
        R = model.real
        default_r = c.radius if c is not None else 0.0
        radius = builder.radii(default_r)
        self.radius_np = radius
        fb = ti.FieldsBuilder()
        self.radius = _field(fb, R, n)
        self.ground_radius = _field(fb, R, n)
        self.collide = _field(fb, ti.i32, n)
        # "big" masses (radius > 1.5x the default, e.g. the pendulum bob) stay out of the grid,
        # so that one large radius does not inflate every cell: every mass checks them directly
        # and they check every mass.
        big = self._collide_mask() & (radius > 1.5 * default_r) if c is not None else np.zeros(n, bool)
        self.big_np = np.nonzero(big)[0]
        self.nbig = len(self.big_np)
        self.is_big = _field(fb, ti.i32, n)
        self.big_list = _field(fb, ti.i32, max(self.nbig, 1))
        self.anchor_k = _field(fb, R, n if self.has_anchor else 1)
        self.anchor_z = _field(fb, R, n if self.has_anchor else 1)
        self.anchor_pos = _field(fb, R, n if self.has_anchor else 1, 3)
        # scalars: ground height, k, z, mu_s, mu_k; contact k, z; skin/2; cell size, origin(3)
        self.params = _field(fb, R, 16)
        self.build_pos = _field(fb, R, n if self.has_contacts else 1, 3)
        # Verlet neighbour lists, rebuilt with the grid: for each mass, the masses of other atoms
        # within r_i + r_j + skin, sorted by index (each mass writes only its own row).
        self.list_capacity = int(capacity // 32 * MAX_NEIGHBOURS) if capacity else MAX_NEIGHBOURS
        self.nbr_list = _field(fb, ti.i32, n * self.list_capacity if self.has_contacts else 1)
        self.nbr_count = _field(fb, ti.i32, n if self.has_contacts else 1)
        self.flags = ti.field(ti.i32, shape=4)  # 0 overflow, 1 skin violations
        # max displacement since build, max step displacement, skin violation seen (0/1): one read
        self.maxes = ti.field(R, shape=3)
        # grid geometry
        if self.has_contacts:
            pos = builder.positions()
            small = self._collide_mask() & ~big
            rmax = float(radius[small].max()) if small.any() else default_r
            cell = 2.0 * rmax + c.skin
            lo = pos.min(0) - 4 * cell
            hi = pos.max(0) + 4 * cell
            if self.has_ground:
                lo[2] = min(lo[2], g.height - 2 * cell)
            dims = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
            while np.prod(dims) > 4_000_000:
                cell *= 1.25
                dims = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
            self.cell = cell
            self.origin = lo
            self.dims = dims
            self.capacity = int(capacity or c.cell_capacity)
        else:
            self.cell, self.origin, self.dims, self.capacity = 1.0, np.zeros(3), np.ones(3, np.int64), 1
        ncell = int(np.prod(self.dims))
        self.ncell = ncell
        self.cell_count = _field(fb, ti.i32, ncell)
        self.cell_items = _field(fb, ti.i32, ncell * self.capacity)
        self._tree = fb.finalize()
        self.built = False
        self.rebuilds = 0
        self.skin_violations = 0
        self.grid_growths = 0

        # fill
        def put(f, arr):
            fill_field(f, arr, len(arr))

        put(self.radius, radius)
        gr = np.zeros(n)
        if g is not None:
            gr = radius.copy() if g.radius is None else np.full(n, g.radius)
        put(self.ground_radius, gr)
        put(self.collide, self._collide_mask().astype(np.int32))
        put(self.is_big, big.astype(np.int32))
        if self.nbig:
            put(self.big_list, self.big_np.astype(np.int32))
        if self.has_anchor:
            ak = np.zeros(n)
            az = np.zeros(n)
            ap = np.zeros((n, 3))
            pos = builder.positions()
            for ids, k, z in springs:
                ak[ids] = k
                az[ids] = z
                ap[ids] = pos[ids]
            put(self.anchor_k, ak)
            put(self.anchor_z, az)
            put(self.anchor_pos, ap)
            self.anchor_np = (ak, az, ap)
        p = np.zeros(16)
        if g is not None:
            p[0:3] = g.height, g.stiffness, g.damping
            if g.friction is not None:
                p[3:5] = g.friction.static, g.friction.kinetic
        if c is not None:
            p[5:8] = c.stiffness, c.damping, 0.5 * c.skin
            p[13] = c.skin
        p[8] = self.cell
        p[9:12] = self.origin
        p[12] = 1.0 / dt
        put(self.params, p)
        self._build_kernels()

    def _collide_mask(self):
        atom = self.builder.atom_ids()
        g = self.builder.ground
        m = np.ones(self.builder.mass_count, bool)
        if g is not None:
            m[g.mass_id] = False
        return m

    def destroy(self):
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None

    # ------------------------------------------------------------------ grid
    def _build_kernels(self):
        n = self.model.n
        cap = self.capacity
        nx, ny, nz = (int(v) for v in self.dims)
        ncell = self.ncell
        params, collide, is_big = self.params, self.collide, self.is_big
        cell_count, cell_items, build_pos = self.cell_count, self.cell_items, self.build_pos
        nbr_list, nbr_count, ncap = self.nbr_list, self.nbr_count, self.list_capacity
        radius, atom = self.radius, self.model.mass_atom
        X = self.state.X
        flags, maxes = self.flags, self.maxes
        has_contacts = self.has_contacts

        @ti.func
        def cell_of(p):
            inv = 1.0 / params[8]
            cx = ti.cast(ti.floor((p[0] - params[9]) * inv), ti.i32)
            cy = ti.cast(ti.floor((p[1] - params[10]) * inv), ti.i32)
            cz = ti.cast(ti.floor((p[2] - params[11]) * inv), ti.i32)
            return ti.Vector([ti.max(0, ti.min(nx - 1, cx)), ti.max(0, ti.min(ny - 1, cy)),
                              ti.max(0, ti.min(nz - 1, cz))])

        self.cell_of = cell_of

        @ti.func
        def sort_slice(arr: ti.template(), base, m):
            """Insertion sort of arr[base : base + m] (short lists: cells, neighbour lists)."""
            for a in range(1, m):
                v = arr[base + a]
                b = a - 1
                while b >= 0:
                    if arr[base + b] > v:
                        arr[base + b + 1] = arr[base + b]
                        b -= 1
                    else:
                        break
                arr[base + b + 1] = v

        @ti.kernel
        def build(bx: ti.i32):
            for c in range(ncell):
                cell_count[c] = 0
            for i in range(n):
                build_pos[i] = X[bx, i]
                if collide[i] != 0 and is_big[i] == 0:
                    cc = cell_of(X[bx, i])
                    c = (cc[0] * ny + cc[1]) * nz + cc[2]
                    slot = ti.atomic_add(cell_count[c], 1)
                    if slot < cap:
                        cell_items[c * cap + slot] = i
                    else:
                        flags[0] = 1
            for c in range(ncell):
                sort_slice(cell_items, c * cap, ti.min(cell_count[c], cap))  # determinism
            for i in range(n):
                cnt = 0
                if collide[i] != 0 and is_big[i] == 0:
                    xi = X[bx, i]
                    cc = cell_of(xi)
                    ai = atom[i]
                    for o in range(27):
                        qx, qy, qz = cc[0] + o // 9 - 1, cc[1] + (o // 3) % 3 - 1, cc[2] + o % 3 - 1
                        if qx >= 0 and qx < nx and qy >= 0 and qy < ny and qz >= 0 and qz < nz:
                            c = (qx * ny + qy) * nz + qz
                            m = ti.min(cell_count[c], cap)
                            for s in range(m):
                                j = cell_items[c * cap + s]
                                if j != i and atom[j] != ai:
                                    dx = xi - X[bx, j]
                                    rr = radius[i] + radius[j] + params[13]
                                    if dx.dot(dx) < rr * rr:
                                        if cnt < ncap:
                                            nbr_list[i * ncap + cnt] = j
                                        cnt += 1
                    if cnt > ncap:
                        flags[0] = 1
                        cnt = ncap
                    sort_slice(nbr_list, i * ncap, cnt)
                nbr_count[i] = cnt

        @ti.kernel
        def measure(bc: ti.i32, bp: ti.i32):
            for _ in range(1):
                maxes[0] = 0.0
                maxes[1] = 0.0
                maxes[2] = ti.cast(flags[1], maxes.dtype)
            for i in range(n):
                if collide[i] != 0 and is_big[i] == 0:
                    d = (X[bc, i] - build_pos[i]).norm()
                    s = (X[bc, i] - X[bp, i]).norm()
                    ti.atomic_max(maxes[0], d)
                    ti.atomic_max(maxes[1], s)

        self._grid_build = build
        self._measure = measure

    def plan(self, state, want: int):
        """Before a launch of ``want`` fused steps: rebuild the grid if a mass may move more than
        half the skin before the launch ends, and say how many steps may be fused safely
        (``want``, or 1 when masses move fast). Returns None when a cell overflowed."""
        if not self.has_contacts:
            return want
        x, xp = state.b_cur, state.b_prev
        budget = 0.5 * self.builder.collisions.skin
        self._measure(x, xp)
        dmax, smax, viol = (float(v) for v in self.maxes.to_numpy())
        # Displacement per step may grow within a launch (impacts): allow 2x the current one.
        violated = viol != 0.0
        if violated:
            self.skin_violations += 1
            self.flags[1] = 0
        if not self.built or violated or dmax + 2.0 * want * smax > budget:
            self._grid_build(x)
            self.rebuilds += 1
            self.built = True
            if self.flags.to_numpy()[0] != 0:
                self.flags[0] = 0
                return None
        if 2.0 * want * smax <= budget:
            return want
        return max(1, int(budget / (2.0 * smax)))

    # ------------------------------------------------------------------ forces (Taichi funcs)
    def make_funcs(self, model, state):
        """Return (env_force, env_finish) Taichi funcs used inside the solver's mass loop."""
        R = model.real
        params, radius, gradius = self.params, self.radius, self.ground_radius
        collide, atom = self.collide, model.mass_atom
        cell_count, cell_items, build_pos, flags = self.cell_count, self.cell_items, self.build_pos, self.flags
        start, e_nbr, e_type, e_link = model.csr_start, model.entry_nbr, model.entry_type, model.entry_link
        lstate = state.link_state
        X = state.X
        ak, az, apos = self.anchor_k, self.anchor_z, self.anchor_pos
        has_ground, has_friction = self.has_ground, self.has_friction
        has_contacts, has_anchor = self.has_contacts, self.has_anchor
        has_cement = model.has_cement
        cap = self.capacity
        nx, ny, nz = (int(v) for v in self.dims)
        cell_of = self.cell_of if has_contacts else None
        contact_damped = self.has_contacts and self.builder.collisions.damping > 0
        mass_inv = model.mass_inv
        nbr_list, nbr_count, ncap = self.nbr_list, self.nbr_count, self.list_capacity
        n_all = model.n
        brute = self.has_contacts and self.builder.collisions.broad_phase == "brute"
        is_big, big_list, nbig = self.is_big, self.big_list, self.nbig

        @ti.func
        def is_contact(i, j, xi, bc):
            """True when j touches i: other atom, closer than r_i + r_j, no intact cement."""
            ok = False
            if j != i and atom[j] != atom[i] and collide[j] != 0:
                dx = xi - X[bc, j]
                rr = radius[i] + radius[j]
                if dx.dot(dx) < rr * rr:
                    ok = True
                    if ti.static(has_cement):
                        for e in range(start[i], start[i + 1]):
                            if e_nbr[e] == j and e_type[e] == L.CEMENT:
                                if lstate[e_link[e]] == 0:
                                    ok = False
            return ok

        @ti.func
        def contact_force(i, j, xi, xpi, bc, bp, inv_t):
            dx = xi - X[bc, j]
            d = ti.sqrt(dx.dot(dx))
            rr = radius[i] + radius[j]
            fs = params[5] * (rr - d)
            if ti.static(contact_damped):
                dpx = xpi - X[bp, j]
                fs -= params[6] * (d - ti.sqrt(dpx.dot(dpx))) * inv_t
            out = ti.Vector([0.0, 0.0, 0.0], dt=R)
            if d > 0.0:
                out = (fs / d) * dx
            return out

        @ti.func
        def env_force(i, xi, xpi, bc, bp):
            """Force on mass i (N) from ground bumper, anchors and contacts; w = normal force."""
            f = ti.Vector([0.0, 0.0, 0.0], dt=R)
            fn = ti.cast(0.0, R)
            inv_t = params[12]
            if ti.static(has_ground):
                h = xi[2] - (params[0] + gradius[i])
                if h < 0.0:
                    vz = (xi[2] - xpi[2]) * inv_t
                    fn = ti.max(-params[1] * h - params[2] * vz, 0.0)
                    f[2] += fn
            if ti.static(has_anchor):
                f += -ak[i] * (xi - apos[i]) - az[i] * (xi - xpi) * inv_t
            if ti.static(has_contacts):
                if collide[i] != 0:
                    # Contacts are summed in increasing index order of the other mass (the
                    # neighbour list is sorted), so the sum is bit-identical to a brute-force
                    # scan over all masses. "Big" masses (the bob) are checked every step.
                    if ti.static(brute):
                        for j in range(n_all):
                            if is_contact(i, j, xi, bc):
                                f += contact_force(i, j, xi, xpi, bc, bp, inv_t)
                    elif is_big[i] != 0:
                        for j in range(n_all):
                            if is_contact(i, j, xi, bc):
                                f += contact_force(i, j, xi, xpi, bc, bp, inv_t)
                    else:
                        if (xi - build_pos[i]).norm_sqr() > params[7] * params[7]:
                            flags[1] = 1
                        base = i * ncap
                        for a in range(nbr_count[i]):
                            j = nbr_list[base + a]
                            if is_contact(i, j, xi, bc):
                                f += contact_force(i, j, xi, xpi, bc, bp, inv_t)
                        for bb in range(nbig):
                            j = big_list[bb]
                            if is_contact(i, j, xi, bc):
                                f += contact_force(i, j, xi, xpi, bc, bp, inv_t)
            return ti.Vector([f[0], f[1], f[2], fn])

        @ti.func
        def env_finish(i, xi, xnew, fn, T2):
            """Dry friction on the ground plane, applied to the predicted position."""
            out = xnew
            if ti.static(has_friction):
                if fn > 0.0:
                    tx = xnew[0] - xi[0]
                    ty = xnew[1] - xi[1]
                    tn = ti.sqrt(tx * tx + ty * ty)
                    need = tn / (T2 * mass_inv[i])  # tangential force that stops it this step
                    if need <= params[3] * fn:
                        out[0] = xi[0]
                        out[1] = xi[1]
                    else:
                        s = params[4] * fn * mass_inv[i] * T2 / tn
                        out[0] = xnew[0] - s * tx
                        out[1] = xnew[1] - s * ty
            return out

        return env_force, env_finish

    # ------------------------------------------------------------------ energies (numpy)
    def energies(self, x, v) -> dict:
        out = {}
        fixed = self.model.np["fixed"]
        if self.has_ground:
            g = self.builder.ground
            gr = self.radius_np if g.radius is None else np.full(len(x), g.radius)
            h = x[:, 2] - (g.height + gr)
            pen = np.where((h < 0) & ~fixed, h, 0.0)
            out["ground"] = 0.5 * g.stiffness * float(np.sum(pen ** 2))
        if self.has_anchor:
            ak, az, ap = self.anchor_np
            out["foundations"] = 0.5 * float(np.sum(ak * np.sum((x - ap) ** 2, axis=1)))
        if self.has_contacts:
            out["contacts"] = float(contact_energy(self, x))
        return out


def contact_pairs_numpy(env, x):
    """Contact pairs (i<j) by brute-force-equivalent KD-tree search: different atoms, closer
    than r_i + r_j, both colliding, not joined by an intact cement link. For tests/energy."""
    from .cement import pairs_within

    r = env.radius_np
    mask = env._collide_mask()
    idx = np.nonzero(mask)[0]
    if len(idx) < 2:
        return np.zeros((0, 2), np.int64)
    p = idx[pairs_within(x[idx], 2.0 * r[idx].max())]
    if not len(p):
        return p
    atom = env.model.np["atom"]
    d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
    keep = (atom[p[:, 0]] != atom[p[:, 1]]) & (d < r[p[:, 0]] + r[p[:, 1]])
    p = p[keep]
    t = env.model.links
    if t.count and np.any(t.type == L.CEMENT):
        st = env.state.link_state.to_numpy()[: t.count]
        cem = (t.type == L.CEMENT) & (st == 0)
        bonded = {(int(a), int(b)) for a, b in t.pairs[cem]}
        keep = np.array([(int(a), int(b)) not in bonded for a, b in p], dtype=bool)
        p = p[keep] if len(p) else p
    return p


def contact_energy(env, x) -> float:
    p = contact_pairs_numpy(env, x)
    if not len(p):
        return 0.0
    r = env.radius_np
    d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
    return 0.5 * env.builder.collisions.stiffness * float(np.sum((r[p[:, 0]] + r[p[:, 1]] - d) ** 2))


def make_environment(builder, model, state, dt, capacity=None):
    """Return the device environment for the solver, or None when the scene has none."""
    has_springs = any(k is not None for _, k, _ in builder.fastened)
    if builder.ground is None and builder.collisions is None and not has_springs:
        return None
    return Environment(builder, model, state, dt, capacity=capacity)
