"""The device funcs of one time step, which the solver's step kernels inline (see
:mod:`tcement.solver` for the scheme, the executions and why the results are the same bits):

- :func:`link_force_func`: the scalar force of one CSR entry, from the force func of its
  type's row of the link-type table (:data:`FORCE_FUNCS`; the cement's with its latch and its
  fatigue counter);
- :func:`drive_funcs`: driven masses (prescribed motions);
- :func:`integrate_func`: a mobile mass's D(n+1) and X(n+1) from its forces;
- :func:`mass_step_func`: one mass's step, gathering its links and dispatching to the above.

Each piece reads only the fields it needs and compiles out what the model does not have
(``ti.static`` on the model's flags).
"""

import taichi as ti

from . import links as L

#: Slots of the solver's constants field (the model's real type: a Python float literal in a
#: kernel would be rounded to Taichi's default f32).
C_T = 0  # time step T, s
C_T2 = 1  # T^2, s^2
C_INV_T = 2  # 1/T, 1/s
C_GRAVITY = 3  # gravity x, y, z in slots 3, 4, 5, m/s^2
C_MEDIUM = 6  # medium damping, N s/m
N_CONSTS = 8


#: The device force func of each link type, by its parameter class (filled by
#: :func:`force_func`): each entry ``factory(M, S)`` returns a ``ti.func``
#: ``(e, d, dp, i, j, bc, bn, step, inv_T) -> scalar force`` (N, > 0 repulsive) of CSR entry
#: ``e`` at distance ``d`` (m), ``dp`` its length one step ago, between masses i and j (state
#: buffers bc -> bn, at step ``step``), the formula of that class's ``law_force``.
FORCE_FUNCS: dict = {}


def force_func(params):
    """Register the decorated factory as the device force of link parameter class ``params``
    (a row of :data:`tcement.links.LINK_TYPES`)."""

    def register(factory):
        FORCE_FUNCS[params] = factory
        return factory

    return register


@force_func(L.ViscoElastic)
def visco_elastic_force(M, S):
    has_damp = M.has_damping
    e_rest, e_k, e_z = M.entry_rest, M.entry_k, M.entry_z

    @ti.func
    def force(e, d, dp, i, j, bc, bn, step, inv_T):
        fs = -e_k[e] * (d - e_rest[e])
        if ti.static(has_damp):
            fs -= e_z[e] * (d - dp) * inv_T
        return fs

    return force


@force_func(L.Buffer)
def buffer_force(M, S):
    R = M.real
    e_rest, e_k = M.entry_rest, M.entry_k

    @ti.func
    def force(e, d, dp, i, j, bc, bn, step, inv_T):
        fs = ti.cast(0.0, R)
        if d < e_rest[e]:
            fs = -e_k[e] * (d - e_rest[e])
        return fs

    return force


@force_func(L.ViscoElasticBuffer)
def visco_elastic_buffer_force(M, S):
    """The visco-elastic force, only while the masses are closer than the threshold."""
    R, e_rest = M.real, M.entry_rest
    visco_elastic = visco_elastic_force(M, S)

    @ti.func
    def force(e, d, dp, i, j, bc, bn, step, inv_T):
        fs = ti.cast(0.0, R)
        if d < e_rest[e]:
            fs = visco_elastic(e, d, dp, i, j, bc, bn, step, inv_T)
        return fs

    return force


@force_func(L.Cement)
def cement_force(M, S):
    """The cement's zones, its latch (a link reaching its free zone, or worn out by fatigue,
    latches as broken, recording the step and where) and its fatigue counter."""
    R, has_damp = M.real, M.has_damping
    e_link, e_rest, e_k, e_z = M.entry_link, M.entry_rest, M.entry_k, M.entry_z
    c_kc, c_kr, c_dpeak, c_dbreak, c_dfree = M.link_kc, M.link_kr, M.link_dpeak, M.link_dbreak, M.link_dfree
    lstate, lstep, lpos, lanc = S.link_state, S.link_break_step, S.link_break_pos, S.link_break_anchor
    A, U = S.anchor, S.offset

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

    @ti.func
    def cement_scalar(e, d, dp, i, j, bc, bn, step, inv_T):
        fs = ti.cast(0.0, R)
        l = e_link[e]
        if lstate[l] == 0:
            d0 = e_rest[e]
            if d >= c_dfree[l] or tired(l, bc):
                # Zone 4 reached (or worn out): latch for ever (both ends write the same values).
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
                    fs = -e_k[e] * (c_dpeak[l] - d0) * (c_dbreak[l] - d) / (c_dbreak[l] - c_dpeak[l])
                if ti.static(has_damp):
                    fs -= e_z[e] * (d - dp) * inv_T
        elif ti.static(has_fat):
            fat_carry(l, bc, bn)  # broken before: the counter stays as it was
        return fs

    return cement_scalar


def link_force_func(M, S):
    """``link_scalar(e, t, d, dp, i, j, bc, bn, step, inv_T)``: the scalar force (N, > 0
    repulsive) of CSR entry ``e`` of type ``t``: the :data:`FORCE_FUNCS` entry of each row of
    :data:`tcement.links.LINK_TYPES` the model has, chosen by its code; the types it does not
    have are compiled out (``ti.static``)."""
    R = M.real
    present = [(lt.code, FORCE_FUNCS[lt.params](M, S)) for lt in L.LINK_TYPES if lt.code in set(M.types_present)]

    @ti.func
    def link_scalar(e, t, d, dp, i, j, bc, bn, step, inv_T):
        fs = ti.cast(0.0, R)
        for code, force in ti.static(present):
            if t == code:
                fs = force(e, d, dp, i, j, bc, bn, step, inv_T)
        return fs

    return link_scalar


_unwired = [lt.name for lt in L.LINK_TYPES if lt.params not in FORCE_FUNCS]
assert not _unwired, f"link types without a device force func (step_funcs.force_func): {_unwired}"


def drive_funcs(M, S):
    """``(driven(i), drive_to(i, bn, step))``: whether mass i follows a prescribed motion, and
    putting it at X0 + p(t(n+1)) with D(n+1) = p(t(n+1)) - p(t(n)) (float64, then rounded once)."""
    R = M.real
    has_drive = M.has_drive
    motion_at = M.motions.make_func() if has_drive else None
    m_drive, m_origin = M.mass_drive, M.drive_origin
    A, U, D = S.anchor, S.offset, S.disp

    @ti.func
    def driven(i):
        out = False
        if ti.static(has_drive):
            out = m_drive[i] >= 0
        return out

    @ti.func
    def drive_to(i, bn, step):
        if ti.static(has_drive):
            k = m_drive[i]
            p1 = motion_at(k, step + 1)
            p0 = motion_at(k, step)
            ai = ti.cast(A[i], ti.f64)
            U[bn, i] = ti.cast((m_origin[i] - ai) + p1, R)
            D[bn, i] = ti.cast(p1 - p0, R)

    return driven, drive_to


def integrate_func(M, S, consts, env_force, env_finish, position_limit: float):
    """``integrate(i, ai, ui, di, xi, f, bc, bn, step)``: D(n+1) and X(n+1) of mobile mass i
    from its link force ``f`` (N) and the environment's (``env_force``/``env_finish``, None when
    the scene has none), gravity and the medium; a position beyond ``position_limit`` (m) or not
    finite records the blow-up (step, mass)."""
    R = M.real
    n = M.n
    has_med = M.medium_damping > 0.0
    has_env = env_force is not None
    lim2 = position_limit ** 2
    mass_inv = M.mass_inv
    U, D, blowup = S.offset, S.disp, S.blowup

    @ti.func
    def integrate(i, ai, ui, di, xi, f, bc, bn, step):
        cT2, cinvT = consts[C_T2], consts[C_INV_T]
        g_vec = ti.Vector([consts[C_GRAVITY], consts[C_GRAVITY + 1], consts[C_GRAVITY + 2]])
        cmed = consts[C_MEDIUM]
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

    return integrate


def mass_step_func(M, S, consts, env_force, env_finish, position_limit: float):
    """``mass_step(i, bc, bn, step)``: step n+1 of mass i from step n (state buffer bc) into
    buffer bn: its links gathered in CSR order (each entry's force from this end), then
    integrated, or moved along its motion when driven; fixed masses stay."""
    R = M.real
    types = set(M.types_present)
    single_type = len(types) == 1
    single_code = min(types) if types else 0
    has_damp, has_links, has_drive = M.has_damping, M.link_capacity > 0, M.has_drive
    has_env = env_force is not None
    start, e_nbr, e_type, e_z = M.csr_start, M.entry_nbr, M.entry_type, M.entry_z
    mass_fixed, m_drive = M.mass_fixed, M.mass_drive
    dprev = S.entry_dprev
    A, U, D = S.anchor, S.offset, S.disp
    anchored = S.anchored
    link_scalar = link_force_func(M, S)
    driven, drive_to = drive_funcs(M, S)
    integrate = integrate_func(M, S, consts, env_force, env_finish, position_limit)

    @ti.func
    def link_sum(i, ai, ui, bc, bn, step):
        """The force (N) of mass i's links on it."""
        cinvT = consts[C_INV_T]
        f = ti.Vector([0.0, 0.0, 0.0], dt=R)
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
        return f

    @ti.func
    def mass_step(i, bc, bn, step):
        cT2 = consts[C_T2]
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
                f = link_sum(i, ai, ui, bc, bn, step)
            if ti.static(has_drive):
                if driven(i):
                    # Its links were evaluated for their state only (cement latches, fatigue):
                    # its position is prescribed. The contact lists follow it.
                    drive_to(i, bn, step)
                    if ti.static(has_env):
                        env_finish(i, xi, D[bn, i], ti.cast(0.0, R), cT2, step)
                else:
                    integrate(i, ai, ui, di, xi, f, bc, bn, step)
            else:
                integrate(i, ai, ui, di, xi, f, bc, bn, step)

    return mass_step
