"""Fatigue of cement: damage that the sum of many small loads brings, up to a break.

Luciani & Godard name three ways an object reaches its breaking stage: an impact, a change of
state, and the accumulation of many weak stresses such as vibrations. The cement law alone gives
only the first (a link breaks when one stretch reaches its free zone). With ``fatigue=`` a
cement link also keeps a damage ``D`` in [0, 1]:

* its load fraction is ``f = (d - d0) / (d_peak - d0)`` (``(d/d0 - 1) / (peak_ratio - 1)``),
  its tension over the peak cohesion, clamped to [0, 1] (compression never tires cement);
* cycles from rest to a load fraction ``f`` fail after ``N(f) = ((f - e) / (1 - e))^(-m)``
  cycles (a Basquin line of an S-N curve: ``m`` the exponent, ``e`` the endurance limit);
  ``f <= e`` never damages, and ``f >= 1`` is a break in one cycle;
* the damage of cycles of different sizes adds up (Miner's rule: ``sum n_k / N_k = 1`` at
  failure); a link whose damage reaches 1 breaks and latches like any broken cement link
  (the step after the cycle that completes it);
* a stretch past its free zone is today's overload break, whatever the damage.

Counting cycles (on the device, every step, for each link): with ``phi(f) = ((f - e)/(1 - e))^m``
for ``f > e`` (0 otherwise, so that ``1/N(f) = phi(f)``), the counter follows f with a
hysteresis ``h`` (a load fraction): while rising it keeps the running peak ``p``; when f falls to
``p - h`` or below, a cycle from the last valley ``v`` to ``p`` is counted and adds
``phi(p) - phi(v)`` to the damage; then, while falling, it keeps the running valley, and when f
rises to ``v + h`` or above it is rising again from that valley. So wiggles smaller than ``h``
(step-to-step noise, a link's own high-frequency ringing) never count, a cycle from rest
(``v = 0``) adds exactly ``1/N(p)``, and a small wiggle high up the load adds only the
difference of the law across it (a ramp with wiggles counts about as one cycle to its top, not
as many). Damage is kept as an integer count of ``1/UNIT`` (exact, order-free sums).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Damage 1 as an integer count (damage is stored as int32 counts of 1/UNIT).
UNIT = 1 << 29


def _finite(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
        raise ValueError(f"Fatigue.{name} must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class Fatigue:
    """Fatigue law of a cement link (dimensionless): ``exponent`` m > 0 of the S-N line
    ``N = ((f - e)/(1 - e))^(-m)``, ``endurance`` e in [0, 1) (a load fraction under which
    cycles never damage), ``hysteresis`` h in (0, 1) (how far, as a load fraction, the load must
    fall back from a peak, or rise from a valley, to count; see :mod:`tcement.fatigue`)."""

    exponent: float = 8.0
    endurance: float = 0.2
    hysteresis: float = 0.02

    def __post_init__(self):
        m = _finite("exponent", self.exponent)
        e = _finite("endurance", self.endurance)
        h = _finite("hysteresis", self.hysteresis)
        if m <= 0:
            raise ValueError(f"Fatigue.exponent must be > 0, got {self.exponent!r}")
        if not 0.0 <= e < 1.0:
            raise ValueError(f"Fatigue.endurance must be in [0, 1) (a load fraction), got {self.endurance!r}")
        if not 0.0 < h < 1.0:
            raise ValueError(f"Fatigue.hysteresis must be in (0, 1) (a load fraction), got {self.hysteresis!r}")
        object.__setattr__(self, "exponent", m)
        object.__setattr__(self, "endurance", e)
        object.__setattr__(self, "hysteresis", h)

    def damage_per_cycle(self, f) -> np.ndarray:
        """phi(f) = 1/N(f): damage of one cycle from rest to load fraction f."""
        return damage_potential(f, self.exponent, self.endurance)

    def cycles_to_failure(self, f) -> np.ndarray:
        """N(f) (inf at or under the endurance, 1 at f >= 1)."""
        phi = self.damage_per_cycle(f)
        with np.errstate(divide="ignore"):
            return np.where(phi > 0, 1.0 / np.where(phi > 0, phi, 1.0), np.inf)


def damage_potential(f, m, e) -> np.ndarray:
    """phi(f) = ((min(f, 1) - e)/(1 - e))^m for f > e, else 0 (numpy)."""
    f = np.minimum(np.asarray(f, dtype=np.float64), 1.0)
    m = np.asarray(m, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    x = np.clip((f - e) / (1.0 - e), 0.0, None)
    return np.where(f > e, x ** m, 0.0)


def load_fraction(d, d0, dpeak) -> np.ndarray:
    """f = (d - d0)/(d_peak - d0) clamped to [0, 1] (numpy)."""
    return np.clip((np.asarray(d, np.float64) - d0) / (dpeak - d0), 0.0, 1.0)


def make_funcs(model, state):
    """Taichi funcs of the cycle counter of :mod:`tcement.fatigue` on the state's
    double-buffered ``link_damage`` and ``link_cycle`` (buffer ``bc`` is read, ``bn`` written,
    so both ends of a link compute and write the same values whatever their order):

    ``tired(l, bc)``: the damage of link l has reached 1 (it breaks at this step);
    ``carry(l, bc, bn)``: copy link l's counter to the next buffer unchanged;
    ``update(l, d, d0, bc, bn)``: count link l's load at distance d (rest length d0, m) into
    the next buffer."""
    import taichi as ti

    R = model.real
    dpeak = model.link_dpeak
    fm, fe, fh = model.link_fat_m, model.link_fat_e, model.link_fat_h
    dmg, cyc = state.link_damage, state.link_cycle
    unit = UNIT

    @ti.func
    def tired(l, bc):
        return dmg[bc, l] >= unit

    @ti.func
    def carry(l, bc, bn):
        dmg[bn, l] = dmg[bc, l]
        cyc[bn, l] = cyc[bc, l]

    @ti.func
    def counts(f, m, e):
        """phi(f) in counts of 1/UNIT (0 at or under the endurance)."""
        c = 0
        if f > e:
            x = (f - e) / (1.0 - e)
            c = ti.cast(ti.pow(x, m) * ti.cast(unit, R) + 0.5, ti.i32)
        return ti.min(c, unit)

    @ti.func
    def update(l, d, d0, bc, bn):
        m = fm[l]
        if m > 0.0:
            f = ti.min(ti.max((d - d0) / (dpeak[l] - d0), 0.0), 1.0)
            h = fh[l]
            vp = cyc[bc, l]
            v, p = vp[0], vp[1]
            total = dmg[bc, l]
            if p >= 0.0:  # rising from the valley v, running peak p
                if f > p:
                    p = f
                elif f <= p - h:
                    e = fe[l]
                    total = ti.min(total + (counts(p, m, e) - counts(v, m, e)), unit)
                    v = f
                    p = -1.0
            else:  # falling: running valley v
                if f < v:
                    v = f
                elif f >= v + h:
                    p = f
            dmg[bn, l] = total
            cyc[bn, l] = ti.Vector([v, p], dt=R)

    return tired, carry, update
