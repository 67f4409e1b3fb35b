"""Float64 numpy reference of one solver step (links, gravity, medium, fixed masses).

Slow and simple on purpose: it is the oracle the Taichi kernels are tested against, written from
the formulas of docs/physics.md, not from the kernel code.
"""

from __future__ import annotations

import numpy as np

from . import links as L


def link_forces(table, x, xp, dt, state):
    """Per-link scalar force (N, > 0 repulsive), unit vectors and the new latched states."""
    i, j = table.pairs[:, 0], table.pairs[:, 1]
    dx = x[i] - x[j]
    d = np.linalg.norm(dx, axis=1)
    dp = np.linalg.norm(xp[i] - xp[j], axis=1)
    rate = (d - dp) / dt
    f = np.zeros(table.count)
    new_state = state.copy()
    for l in range(table.count):
        t = table.type[l]
        k, z, r = table.k[l], table.z[l], table.rest[l]
        if t == L.VISCO_ELASTIC:
            f[l] = -k * (d[l] - r) - z * rate[l]
        elif t == L.BUFFER:
            f[l] = -k * (d[l] - r) if d[l] < r else 0.0
        elif t == L.VISCO_ELASTIC_BUFFER:
            f[l] = (-k * (d[l] - r) - z * rate[l]) if d[l] < r else 0.0
        elif t == L.CEMENT:
            if state[l] != 0:
                f[l] = 0.0
            elif d[l] >= table.dfree[l]:
                new_state[l] = 1
                f[l] = 0.0
            else:
                f[l] = float(L.cement_force(d[l], r, k, table.kc[l], table.kr[l], table.dpeak[l],
                                            table.dbreak[l], table.dfree[l]))
                if d[l] < table.dbreak[l]:
                    f[l] -= z * rate[l]
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(d[:, None] > 0, dx / d[:, None], 0.0)
    return f, u, new_state


def step(x, xp, masses, fixed, table, dt, gravity=(0.0, 0.0, 0.0), medium=0.0, state=None):
    """One position-Verlet step. Returns (X(n+1), new link states)."""
    x = np.asarray(x, np.float64)
    xp = np.asarray(xp, np.float64)
    state = np.zeros(table.count, np.int32) if state is None else np.asarray(state)
    F = np.zeros_like(x)
    new_state = state
    if table.count:
        f, u, new_state = link_forces(table, x, xp, dt, state)
        np.add.at(F, table.pairs[:, 0], f[:, None] * u)
        np.add.at(F, table.pairs[:, 1], -f[:, None] * u)
    m = np.asarray(masses, np.float64)[:, None]
    F = F + m * np.asarray(gravity, np.float64) - medium * (x - xp) / dt
    xn = 2.0 * x - xp + dt * dt * F / m
    xn = np.where(np.asarray(fixed, bool)[:, None], x, xn)
    return xn, new_state
