"""Interaction (LIA) parameter types.

Each class describes the force law of a link between two masses in the CORDIS-ANIMA sense.
With ``d = |X1 - X2|`` and ``u = (X1 - X2) / d`` the force on mass 1 is ``f * u`` and on mass 2
``-f * u``; a positive scalar ``f`` pushes the masses apart.

All values are SI: stiffness in N/m, damping (viscosity) in N*s/m, lengths in m.
Parameters may be scalars or per-link arrays (bulk :meth:`SceneBuilder.add_links`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

# Link type codes used by the kernels (their switch values; ``ti.static`` needs plain ints).
# :data:`LINK_TYPES` at the end of this module gives each its name and parameter class.
VISCO_ELASTIC = 0
BUFFER = 1
VISCO_ELASTIC_BUFFER = 2
CEMENT = 3


def _check_nonneg(owner: str, name: str, value) -> None:
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")
    if np.any(arr < 0):
        raise ValueError(f"{owner}.{name} must be >= 0, got {value!r}")


def _check_pos(owner: str, name: str, value) -> None:
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{owner}.{name} must be finite and > 0, got {value!r}")


class LinkParams:
    """Base class of link parameter sets.

    Each type also carries its force law in float64 numpy, over the links ``s`` (an index array)
    of a :class:`tcement.builder.LinkTable` ``t``: :meth:`law_force` (the oracle the reference
    step uses), :meth:`law_energy` (the run's energy balance) and :meth:`law_max_slope` (the
    stability bound). The step kernels implement the same formulas, one device force func per
    type (``tcement.step_funcs.FORCE_FUNCS``).
    """

    type_code: int = -1
    #: The rest length is the parameter ``threshold`` (buffers), not the distance at creation.
    rest_from_threshold = False

    def table_columns(self, rest, nl: int, broadcast) -> dict:
        """This type's own columns of :class:`tcement.builder.LinkTable` for ``nl`` new links of
        rest length ``rest`` (m), beyond the common pairs, type, rest, k, z and level (the
        builder fills every other column with 0). ``broadcast(value, nl, name)`` gives a
        per-link array of a scalar or checks the length of an array."""
        return {}
    #: Fields that are not numbers (checked by the subclass).
    _not_numbers: tuple = ()

    @staticmethod
    def law_force(t, s, d, rate, state):
        """``(f, state)``: scalar force (N, > 0 repulsive) of links ``s`` at distance ``d`` (m)
        moving apart at ``rate`` (m/s), and their latch after this step (``state`` in: 0
        intact, 1 broken)."""
        raise NotImplementedError

    @staticmethod
    def law_energy(t, s, d, state):
        """Elastic potential energy (J) of links ``s`` at distance ``d`` (m)."""
        raise NotImplementedError

    @staticmethod
    def law_max_slope(t, s):
        """The stiffest slope |df/dd| (N/m) anywhere in the force profile of links ``s``."""
        return t.k[s]

    def _validate(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None or f.name in self._not_numbers:
                continue
            _check_nonneg(type(self).__name__, f.name, v)

    def __post_init__(self) -> None:
        self._validate()


@dataclass(frozen=True)
class ViscoElastic(LinkParams):
    """Linear spring and dashpot: ``f = -k (d - d0) - z (d(n) - d(n-1)) / T``.

    stiffness: k, N/m. damping: z, N*s/m. The rest length d0 is given to ``add_link``
    (default: the current distance).
    """

    stiffness: object = 0.0
    damping: object = 0.0
    type_code = VISCO_ELASTIC

    @staticmethod
    def law_force(t, s, d, rate, state):
        return -t.k[s] * (d - t.rest[s]) - t.z[s] * rate, state

    @staticmethod
    def law_energy(t, s, d, state):
        return 0.5 * t.k[s] * (d - t.rest[s]) ** 2


@dataclass(frozen=True)
class Buffer(LinkParams):
    """Thresholded spring (paper: "buffer"): ``f = -k (d - de0)`` while ``d < de0``, else 0.

    stiffness: k, N/m. threshold: de0, m (the contact distance).
    """

    stiffness: object = 0.0
    threshold: object = 0.0
    type_code = BUFFER
    rest_from_threshold = True

    def _validate(self) -> None:
        _check_nonneg("Buffer", "stiffness", self.stiffness)
        _check_pos("Buffer", "threshold", self.threshold)

    @staticmethod
    def law_force(t, s, d, rate, state):
        r = t.rest[s]
        return np.where(d < r, -t.k[s] * (d - r), 0.0), state

    @staticmethod
    def law_energy(t, s, d, state):
        r = t.rest[s]
        return np.where(d < r, 0.5 * t.k[s] * (d - r) ** 2, 0.0)


@dataclass(frozen=True)
class ViscoElasticBuffer(LinkParams):
    """Buffer with a dashpot acting together with it, both only while ``d < de0``.

    stiffness: k, N/m. threshold: de0, m. damping: z, N*s/m.
    """

    stiffness: object = 0.0
    threshold: object = 0.0
    damping: object = 0.0
    type_code = VISCO_ELASTIC_BUFFER
    rest_from_threshold = True

    def _validate(self) -> None:
        _check_nonneg("ViscoElasticBuffer", "stiffness", self.stiffness)
        _check_nonneg("ViscoElasticBuffer", "damping", self.damping)
        _check_pos("ViscoElasticBuffer", "threshold", self.threshold)

    @staticmethod
    def law_force(t, s, d, rate, state):
        r = t.rest[s]
        return np.where(d < r, -t.k[s] * (d - r) - t.z[s] * rate, 0.0), state

    law_energy = staticmethod(Buffer.law_energy)


@dataclass(frozen=True)
class Cement(LinkParams):
    """The "instantaneous cement set" link: a four-zone force profile over the distance ``d``.

    ``d0`` is the rest length, set to the distance at cementing time. With
    ``d_peak = peak_ratio*d0``, ``d_break = break_ratio*d0``, ``d_free = free_ratio*d0``:

    1. ``d < d0``: repulsive buffer ``f = -compression_stiffness*(d - d0)`` (> 0).
    2. ``d0 <= d < d_break``: cohesion. ``f = -stiffness*(d - d0)`` up to ``d_peak``, then the
       attraction falls linearly to zero at ``d_break``.
    3. ``d_break <= d < d_free``: a small triangular repulsion of slope ``repulsion_stiffness``
       (peak ``repulsion_stiffness*(d_free - d_break)/2`` in the middle), so separated pieces
       do not stick again.
    4. ``d >= d_free``: no force; reaching this zone latches the link as broken for ever.

    Viscosity ``damping`` acts in zones 1 and 2. A broken link gives no force at all (collisions,
    when enabled, take over). Units: N/m, N*s/m, ratios dimensionless.
    ``fatigue=tc.Fatigue(exponent, endurance)``: the link also wears under repeated loads
    below its peak and breaks when its damage reaches 1 (see :mod:`tcement.fatigue`); None
    (the default): no fatigue, and the fatigue code is compiled out.
    ``compression_stiffness`` defaults to ``stiffness``; ``repulsion_stiffness`` to
    ``0.1*stiffness``.
    """

    stiffness: object = 0.0
    damping: object = 0.0
    compression_stiffness: object = None
    repulsion_stiffness: object = None
    peak_ratio: object = 1.01
    break_ratio: object = 1.03
    free_ratio: object = 1.06
    fatigue: object = None
    type_code = CEMENT
    _not_numbers = ("fatigue",)

    def _validate(self) -> None:
        super()._validate()
        if self.fatigue is not None:
            from .fatigue import Fatigue

            if not isinstance(self.fatigue, Fatigue):
                raise ValueError(f"Cement.fatigue must be tc.Fatigue(...) or None, got {self.fatigue!r}")
        p = np.asarray(self.peak_ratio, dtype=np.float64)
        b = np.asarray(self.break_ratio, dtype=np.float64)
        f = np.asarray(self.free_ratio, dtype=np.float64)
        if np.any(p <= 1.0) or np.any(b <= p) or np.any(f <= b):
            raise ValueError(
                "Cement ratios must satisfy 1 < peak_ratio < break_ratio < free_ratio, got "
                f"peak_ratio={self.peak_ratio!r}, break_ratio={self.break_ratio!r}, "
                f"free_ratio={self.free_ratio!r}"
            )

    @property
    def kc(self):
        return self.stiffness if self.compression_stiffness is None else self.compression_stiffness

    def table_columns(self, rest, nl: int, broadcast) -> dict:
        """Compression and repulsion slopes, the three zone distances (the ratios times the rest
        length) and, with fatigue, its exponent, endurance and counting hysteresis."""
        cols = {"kc": broadcast(self.kc, nl, "compression_stiffness"),
                "kr": broadcast(self.kr, nl, "repulsion_stiffness"),
                "dpeak": rest * broadcast(self.peak_ratio, nl, "peak_ratio"),
                "dbreak": rest * broadcast(self.break_ratio, nl, "break_ratio"),
                "dfree": rest * broadcast(self.free_ratio, nl, "free_ratio")}
        fat = self.fatigue
        if fat is not None:
            cols.update(fat_m=np.full(nl, fat.exponent), fat_e=np.full(nl, fat.endurance),
                        fat_h=np.full(nl, fat.hysteresis))
        return cols

    @staticmethod
    def _profile(t, s) -> tuple:
        return t.rest[s], t.k[s], t.kc[s], t.kr[s], t.dpeak[s], t.dbreak[s], t.dfree[s]

    @staticmethod
    def law_force(t, s, d, rate, state):
        """Broken links give nothing; reaching d_free latches; viscosity in zones 1 and 2."""
        prof = Cement._profile(t, s)
        dfree, dbreak = prof[6], prof[5]
        intact = state == 0
        latch = intact & (d >= dfree)
        f = cement_force(d, *prof) - np.where(d < dbreak, t.z[s] * rate, 0.0)
        f = np.where(intact & ~latch, f, 0.0)
        return f, np.where(latch, 1, state).astype(np.asarray(state).dtype)

    @staticmethod
    def law_energy(t, s, d, state):
        """A broken link keeps the energy spent breaking it (its value at d_free) as a constant."""
        prof = Cement._profile(t, s)
        e = cement_energy(d, *prof)
        if state is not None:
            e = np.where(state != 0, cement_energy(prof[6], *prof), e)
        return e

    @staticmethod
    def law_max_slope(t, s):
        """The largest of cohesion, compression, zone-3 repulsion and the post-peak fall."""
        d0, k, kc, kr, dpeak, dbreak, _ = Cement._profile(t, s)
        fall = k * (dpeak - d0) / np.maximum(dbreak - dpeak, 1e-300)
        return np.maximum.reduce([k, kc, kr, fall])

    @property
    def kr(self):
        return (
            0.1 * np.asarray(self.stiffness, dtype=np.float64)
            if self.repulsion_stiffness is None
            else self.repulsion_stiffness
        )



class LinkType(NamedTuple):
    """One link type: its kernel code, its name (messages, trajectory.h5, exports) and its
    parameter class."""

    code: int
    name: str
    params: type

    @property
    def parameters(self) -> tuple:
        """Names of the parameters a user gives (the fields of :attr:`params`)."""
        return tuple(f.name for f in fields(self.params))


#: Every link type, in code order (code k is row k): the one declaration the builder, the
#: stability bound's messages, the trajectory's ``/links/type`` names and the exports read.
LINK_TYPES = tuple(LinkType(cls.type_code, name, cls) for name, cls in (
    ("visco-elastic", ViscoElastic),
    ("buffer", Buffer),
    ("visco-elastic buffer", ViscoElasticBuffer),
    ("cement", Cement),
))
assert [t.code for t in LINK_TYPES] == list(range(len(LINK_TYPES))), "link codes must be 0, 1, 2, ..."
#: code -> name.
TYPE_NAMES = {t.code: t.name for t in LINK_TYPES}


def by_type(table):
    """``(LinkType, indices)`` for each type present in ``table`` (a LinkTable), code order."""
    for lt in LINK_TYPES:
        s = np.nonzero(table.type == lt.code)[0]
        if len(s):
            yield lt, s


def link_type(code: int) -> LinkType:
    """The :class:`LinkType` of a code (ValueError naming the known codes otherwise)."""
    if isinstance(code, (int, np.integer)) and 0 <= int(code) < len(LINK_TYPES):
        return LINK_TYPES[int(code)]
    known = ", ".join(f"{t.code} {t.name}" for t in LINK_TYPES)
    raise ValueError(f"unknown link type code {code!r} (known: {known})")


def cement_force(d, d0, k, kc, kr, dpeak, dbreak, dfree):
    """Scalar elastic cement force (N, > 0 repulsive) of an intact link at distance ``d`` (numpy).

    Used by the reference implementation, the energy and the profile plots; the kernels
    implement the same formulas.
    """
    d = np.asarray(d, dtype=np.float64)
    fpeak = -k * (dpeak - d0)
    out = np.where(
        d < d0,
        -kc * (d - d0),
        np.where(
            d < dpeak,
            -k * (d - d0),
            np.where(
                d < dbreak,
                fpeak * (dbreak - d) / (dbreak - dpeak),
                np.where(d < dfree, kr * np.minimum(d - dbreak, dfree - d), 0.0),
            ),
        ),
    )
    return out


def cement_energy(d, d0, k, kc, kr, dpeak, dbreak, dfree):
    """Potential energy (J) of an intact cement link: ``U(d) = -int_{d0}^{d} f``, 0 at ``d0``.

    Beyond ``d_free`` the energy is the constant ``U(d_free)`` (the work needed to break).
    """
    d = np.asarray(d, dtype=np.float64)
    fpeak = k * (dpeak - d0)  # magnitude of the peak attraction
    u_peak = 0.5 * k * (dpeak - d0) ** 2
    u_break = u_peak + 0.5 * fpeak * (dbreak - dpeak)
    mid = 0.5 * (dbreak + dfree)
    u_mid = u_break - 0.5 * kr * (mid - dbreak) ** 2
    u_free = u_mid - 0.5 * kr * (dfree - mid) ** 2
    s = np.clip((d - dpeak) / (dbreak - dpeak), 0.0, 1.0)
    e = np.where(
        d < d0,
        0.5 * kc * (d - d0) ** 2,
        np.where(
            d < dpeak,
            0.5 * k * (d - d0) ** 2,
            np.where(
                d < dbreak,
                u_peak + fpeak * (dbreak - dpeak) * (s - 0.5 * s * s),
                np.where(
                    d < mid,
                    u_break - 0.5 * kr * (d - dbreak) ** 2,
                    np.where(d < dfree, u_mid - (0.5 * kr * (dfree - mid) ** 2 - 0.5 * kr * (dfree - d) ** 2), u_free),
                ),
            ),
        ),
    )
    return e
