"""Stability bound of position Verlet on a mass-spring network (numpy, no Taichi).

For one oscillator with ``K = k T^2 / m`` and ``Z = z T / m`` the scheme is stable iff
``0 <= Z < 2`` and ``K + 2 Z < 4``. For a network we bound the largest eigenvalues of
``M^-1 K`` and ``M^-1 Z`` per mass with Gershgorin discs: for every mobile mass i,

    T^2 * 2 * sum_j k_ij / m_i  +  2 T * 2 * sum_j z_ij / m_i  <  4,

summing the stiffest slope of every link incident to i, plus the ground bumper and the worst-case
number of simultaneous contacts. The safe step is the smallest positive root over all masses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import links as L


class UnstableTimeStep(ValueError):
    """The requested time step exceeds the stability bound."""


@dataclass
class StabilityReport:
    dt_max: float  # s, largest safe step (inf if nothing is stiff)
    mass: int  # index of the limiting mass (-1 if none)
    sum_k: np.ndarray  # (n,) N/m per mass
    sum_z: np.ndarray  # (n,) N*s/m per mass


def link_max_slope(table) -> np.ndarray:
    """Stiffest slope |df/dd| (N/m) reached anywhere in each link's force profile."""
    k = table.k.copy()
    for lt, s in L.by_type(table):  # each type's own law (tcement.links)
        k[s] = lt.params.law_max_slope(table, s)
    return k


def per_mass_sums(n: int, table, extra_k=None, extra_z=None):
    """Sum of link stiffness slopes and dampings per mass (N/m, N*s/m)."""
    sk = np.zeros(n)
    sz = np.zeros(n)
    if table.count:
        kmax = link_max_slope(table)
        for c in (0, 1):
            np.add.at(sk, table.pairs[:, c], kmax)
            np.add.at(sz, table.pairs[:, c], table.z)
    if extra_k is not None:
        sk += extra_k
    if extra_z is not None:
        sz += extra_z
    return sk, sz


def max_stable_dt(masses, fixed, sum_k, sum_z) -> StabilityReport:
    """Largest T with ``T^2 * 2 Sk/m + 2 T * 2 Sz/m < 4`` for every mobile mass."""
    m = np.asarray(masses, dtype=np.float64)
    mobile = ~np.asarray(fixed, dtype=bool)
    a = 2.0 * sum_k / m
    b = 4.0 * sum_z / m
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(b * b + 16.0 * a)
        t = np.where(a > 0, (-b + disc) / (2.0 * a), np.where(b > 0, 4.0 / b, np.inf))
        # (-b + disc) loses precision when b >> a; use the conjugate form.
        t = np.where(a > 0, 8.0 / (b + disc), t)
    t = np.where(mobile, t, np.inf)
    if t.size == 0 or not np.isfinite(t).any():
        return StabilityReport(np.inf, -1, sum_k, sum_z)
    i = int(np.argmin(t))
    return StabilityReport(float(t[i]), i, sum_k, sum_z)


def describe_mass_links(i: int, table, limit: int = 8) -> str:
    """Short text listing the links incident to mass i (for error messages)."""
    if not table.count:
        return "no links"
    sel = np.nonzero((table.pairs[:, 0] == i) | (table.pairs[:, 1] == i))[0]
    kmax = link_max_slope(table)
    parts = []
    for l in sel[:limit]:
        other = int(table.pairs[l, 1] if table.pairs[l, 0] == i else table.pairs[l, 0])
        parts.append(f"#{int(l)} {L.TYPE_NAMES[int(table.type[l])]} to mass {other} "
                     f"(k={kmax[l]:.4g} N/m, z={table.z[l]:.4g} N*s/m)")
    more = f" and {len(sel) - limit} more" if len(sel) > limit else ""
    return f"{len(sel)} links: " + "; ".join(parts) + more


def scene_report(builder) -> StabilityReport:
    """The bound of a scene under construction (numpy only): its links, the ground, the worst
    case of contacts, foundation springs and the medium, per mass."""
    table = builder.link_table()
    extra_k = np.zeros(builder.mass_count)
    extra_z = np.full(builder.mass_count, builder.medium_damping)
    for part in (builder.ground, builder.collisions):
        if part is not None:
            k, z = part.stiffness_bound(builder)
            extra_k += k
            extra_z += z
    for ids, k, z in builder.fastened:
        if k is not None:
            extra_k[ids] += k
            extra_z[ids] += z
    sk, sz = per_mass_sums(builder.mass_count, table, extra_k, extra_z)
    return max_stable_dt(builder.masses(), builder.fixed(), sk, sz)
