"""Float64 numpy reference of one solver step (links, gravity, medium, fixed masses).

Slow and simple on purpose: it is the oracle the Taichi kernels are tested against, written from
the formulas of docs/physics.md, not from the kernel code. Each link type's force law is its own
``law_force`` in :mod:`tcement.links` (the table of link types), read here type by type.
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
    for lt, s in L.by_type(table):  # each type's own law (tcement.links)
        f[s], new_state[s] = lt.params.law_force(table, s, d[s], rate[s], state[s])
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
