"""Colours (linear RGB in [0, 1]) for masses, fragments, cement zones, speeds, strains, ground and
background."""

from __future__ import annotations

import numpy as np

#: Fragment / atom palette: mid-tone colours far from the pure blue, green, yellow and red of the
#: cement zones, neighbours in the list well apart.
PALETTE = np.array([
    [0.85, 0.55, 0.30],  # ochre
    [0.36, 0.55, 0.78],  # steel blue
    [0.78, 0.45, 0.62],  # mauve
    [0.46, 0.70, 0.56],  # sage
    [0.88, 0.75, 0.48],  # sand
    [0.55, 0.47, 0.78],  # lavender
    [0.80, 0.42, 0.38],  # terracotta
    [0.40, 0.68, 0.74],  # teal
    [0.70, 0.64, 0.56],  # stone
    [0.62, 0.74, 0.40],  # olive
    [0.50, 0.50, 0.60],  # slate
    [0.92, 0.60, 0.55],  # salmon
])
FIXED_COLOR = np.array([0.28, 0.29, 0.32])  # atoms made only of fixed masses (pivots, supports)
NEUTRAL_COLOR = np.array([0.80, 0.80, 0.78])  # masses a colour mode says nothing about

#: Cement link colours by zone (docs/physics.md, the instantaneous cement set).
CEMENT_COMPRESSION = np.array([0.15, 0.40, 1.00])  # zone 1, d < d0
CEMENT_COHESION_LOW = np.array([0.10, 0.85, 0.25])  # zone 2 start, d = d0
CEMENT_COHESION_HIGH = np.array([1.00, 0.90, 0.05])  # zone 2 end, d -> d_break
CEMENT_REPULSION = np.array([0.95, 0.08, 0.08])  # zone 3 (and d >= d_free before it latches)

GROUND_LIGHT = np.array([0.84, 0.83, 0.80])
GROUND_DARK = np.array([0.75, 0.74, 0.71])
BACKGROUND_TOP = np.array([0.93, 0.95, 0.98])
BACKGROUND_BOTTOM = np.array([0.60, 0.65, 0.72])


def palette_colors(ids) -> np.ndarray:
    """(n, 3) colours for integer ids (fragment or atom numbers), cycling through :data:`PALETTE`."""
    ids = np.asarray(ids, dtype=np.int64)
    return PALETTE[np.mod(ids, len(PALETTE))]


#: Relative dead band below d0 still drawn as zone 2: positions are read back in f32, so a link
#: exactly at rest would otherwise flicker between the two colours.
REST_TOLERANCE = 1e-5


def cement_zone(d, rest, dbreak, dfree) -> np.ndarray:
    """Zone number (1..4) of cement links at distance ``d`` (m) from their rest length, break and
    free distances (m); ``d`` within :data:`REST_TOLERANCE` below ``rest`` counts as zone 2."""
    d = np.asarray(d, dtype=np.float64)
    rest = np.asarray(rest, dtype=np.float64)
    zone = np.where(d < dbreak, 2, np.where(d < dfree, 3, 4))
    return np.where(d < rest * (1.0 - REST_TOLERANCE), 1, zone).astype(np.int8)


def cement_colors(d, rest, dbreak, dfree) -> np.ndarray:
    """(l, 3) colour of cement links by zone: zone 1 blue, zone 2 green turning yellow as ``d``
    nears ``d_break``, zone 3 (and beyond, until the link latches broken) red."""
    d = np.asarray(d, dtype=np.float64)
    rest = np.asarray(rest, dtype=np.float64)
    span = np.maximum(np.asarray(dbreak, dtype=np.float64) - rest, 1e-30)
    s = np.clip((d - rest) / span, 0.0, 1.0)[:, None]
    coh = (1.0 - s) * CEMENT_COHESION_LOW + s * CEMENT_COHESION_HIGH
    zone = cement_zone(d, rest, dbreak, dfree)[:, None]
    return np.where(zone == 1, CEMENT_COMPRESSION, np.where(zone == 2, coh, CEMENT_REPULSION))


#: Sequential scale of the "speed" mode, dark blue (rest) through teal and green to yellow.
SPEED_SCALE = np.array([
    [0.20, 0.16, 0.42],
    [0.17, 0.38, 0.58],
    [0.12, 0.60, 0.58],
    [0.42, 0.80, 0.38],
    [0.99, 0.91, 0.15],
])
STRAIN_SHORTER = np.array([0.10, 0.30, 0.95])  # "stretch" mode, fully compressed
STRAIN_LONGER = np.array([0.95, 0.12, 0.10])  # "stretch" mode, fully stretched


#: "damage" mode: fatigue damage 0 (neutral grey) to 1 (worn out: red), through yellow and orange.
DAMAGE_SCALE = np.array([
    NEUTRAL_COLOR,
    [0.98, 0.86, 0.20],
    [0.96, 0.50, 0.10],
    [0.85, 0.08, 0.08],
])


def scale_colors(s, scale) -> np.ndarray:
    """(n, 3) colours of values ``s`` in [0, 1] (clipped), linearly along the colours ``scale``."""
    s = np.clip(np.asarray(s, dtype=np.float64).reshape(-1), 0.0, 1.0) * (len(scale) - 1)
    k = np.minimum(s.astype(np.int64), len(scale) - 2)
    w = (s - k)[:, None]
    return (1.0 - w) * scale[k] + w * scale[k + 1]


def speed_colors(s) -> np.ndarray:
    """(n, 3) colours of values ``s`` in [0, 1] (clipped) on :data:`SPEED_SCALE`."""
    return scale_colors(s, SPEED_SCALE)


def damage_colors(dmg) -> np.ndarray:
    """(n, 3) colours of fatigue damages in [0, 1] on :data:`DAMAGE_SCALE`."""
    return scale_colors(dmg, DAMAGE_SCALE)


def strain_colors(e) -> np.ndarray:
    """(n, 3) colours of signed strains ``e`` given as fractions of their full-colour strain:
    :data:`NEUTRAL_COLOR` at 0, :data:`STRAIN_SHORTER` at -1 and below, :data:`STRAIN_LONGER` at 1 and
    above, along the square root of the magnitude so that small strains show."""
    e = np.asarray(e, dtype=np.float64).reshape(-1)
    w = np.sqrt(np.clip(np.abs(e), 0.0, 1.0))[:, None]
    end = np.where((e < 0)[:, None], STRAIN_SHORTER, STRAIN_LONGER)
    return (1.0 - w) * NEUTRAL_COLOR + w * end
