"""Prescribed motions (numpy only): what a driven mass or a shaking ground follows.

A motion gives a displacement ``p(t)`` (m, a 3-vector) from the place where the driven mass was
put, as a function of the simulation time ``t`` (s, ``sim.time``). Driven masses are fixed masses
that the step kernel moves to ``X0 + p(t)`` at every step (no host work per step); see
:meth:`tcement.SceneBuilder.drive` and :meth:`tcement.SceneBuilder.shake`.

Each motion kind has a code (``KIND``) and packs its parameters into a row of numbers for the
device table (:mod:`tcement.motion.device`); the kernels evaluate only the kinds a scene uses.
Kinds: :class:`Sinusoid`, :class:`Samples` (a table of times and displacements, linearly
interpolated) and :class:`MotionSum` (motions added together, e.g. shakes one after another:
``tc.Sinusoid(...) + tc.Sinusoid(...)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SINUSOID = 0
SAMPLES = 1
SUM = 2
#: Numbers per motion in the device table.
ROW = 8


def _number(owner, name, v, lo=None, strict=False):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
        raise ValueError(f"{owner}.{name} must be a finite number, got {v!r}")
    if lo is not None and (v <= lo if strict else v < lo):
        raise ValueError(f"{owner}.{name} must be {'>' if strict else '>='} {lo}, got {v!r}")
    return float(v)


class Motion:
    """Base of prescribed motions: ``displacement(t)`` (m) from the placement at time ``t`` (s)."""

    KIND = -1

    def displacement(self, t) -> np.ndarray:
        raise NotImplementedError

    def row(self) -> np.ndarray:
        """The motion's parameters for the device table (ROW float64 numbers)."""
        raise NotImplementedError

    def samples(self):
        """(times (s,), displacements (s, 3)) a table motion stores on the device; none here."""
        return np.zeros(0), np.zeros((0, 3))

    def parts(self) -> tuple:
        """The motions this one adds up (itself for a single motion)."""
        return (self,)

    def __add__(self, other):
        if not isinstance(other, Motion):
            return NotImplemented
        return MotionSum(self.parts() + other.parts())


@dataclass(frozen=True)
class Sinusoid(Motion):
    """``p(t) = r(t) * amplitude * sin(2 pi frequency (t - start) + phase)`` for ``t >= start``,
    0 before. ``r`` grows linearly from 0 to 1 over ``ramp`` seconds after ``start`` (1 at once
    when ``ramp`` is 0). amplitude: (ax, ay, az) m; frequency: Hz (> 0); phase: rad; start,
    ramp: s (>= 0). ``duration`` (s, > 0; None: for ever): the shaking stops ``duration`` after
    ``start``, its amplitude falling linearly to 0 over the last ``ramp`` seconds (at most half
    the duration). With a phase other than 0 (or pi) and no ramp the motion jumps at ``start``;
    at the end of a ramp the velocity jumps by ``amplitude * sin(2 pi frequency ramp + phase) /
    ramp`` (a kick), none when the ramp lasts a whole number of half periods (phase 0)."""

    amplitude: tuple = (0.0, 0.0, 0.0)
    frequency: float = 1.0
    phase: float = 0.0
    start: float = 0.0
    ramp: float = 0.0
    duration: float | None = None

    KIND = SINUSOID

    def __post_init__(self):
        try:
            a = np.asarray(self.amplitude, dtype=np.float64)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"Sinusoid.amplitude must be three finite numbers (ax, ay, az) m, got {self.amplitude!r}")
        object.__setattr__(self, "amplitude", tuple(float(v) for v in a))
        object.__setattr__(self, "frequency", _number("Sinusoid", "frequency", self.frequency, 0.0, strict=True))
        object.__setattr__(self, "phase", _number("Sinusoid", "phase", self.phase))
        object.__setattr__(self, "start", _number("Sinusoid", "start", self.start, 0.0))
        object.__setattr__(self, "ramp", _number("Sinusoid", "ramp", self.ramp, 0.0))
        if self.duration is not None:
            object.__setattr__(self, "duration", _number("Sinusoid", "duration", self.duration, 0.0, strict=True))
            if 2.0 * self.ramp > self.duration:
                raise ValueError(f"Sinusoid: a ramp of {self.ramp} s up and down does not fit in a duration of "
                                 f"{self.duration} s")

    def envelope(self, t) -> np.ndarray:
        """r(t): 0 before ``start``, then a linear growth to 1 over ``ramp`` (s)."""
        t = np.asarray(t, dtype=np.float64)
        s = t - self.start
        if self.ramp > 0:
            r = np.clip(s / self.ramp, 0.0, 1.0)
            if self.duration is not None:
                r = np.minimum(r, np.clip((self.duration - s) / self.ramp, 0.0, 1.0))
        else:
            r = np.ones_like(s)
        end = np.inf if self.duration is None else self.duration
        return np.where((s >= 0) & (s < end), r, 0.0)

    def displacement(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        arg = 2.0 * math.pi * self.frequency * (t - self.start) + self.phase
        r = self.envelope(t) * np.sin(arg)
        return r[..., None] * np.asarray(self.amplitude)

    def row(self) -> np.ndarray:
        ax, ay, az = self.amplitude
        return np.array([ax, ay, az, 2.0 * math.pi * self.frequency, self.phase, self.start,
                         1.0 / self.ramp if self.ramp > 0 else 0.0,
                         -1.0 if self.duration is None else self.duration])


@dataclass(frozen=True)
class Samples(Motion):
    """A table of displacements: ``times`` (s, strictly increasing) and ``displacements``
    ((s, 3) m from the placement), linearly interpolated; before the first time the first
    displacement, after the last the last one (start the table at 0 displacement for a motion
    without a jump)."""

    times: tuple = (0.0,)
    displacements: tuple = ((0.0, 0.0, 0.0),)

    KIND = SAMPLES

    def __post_init__(self):
        try:
            t = np.asarray(self.times, dtype=np.float64).reshape(-1)
            p = np.asarray(self.displacements, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("Samples needs numeric times (s,) and displacements (s, 3)") from None
        if t.size < 1 or p.shape != (t.size, 3) or not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ValueError(f"Samples: times must be (s,) and displacements (s, 3), finite; got {t.shape} and "
                             f"{p.shape}")
        if np.any(np.diff(t) <= 0):
            raise ValueError("Samples.times must be strictly increasing")
        object.__setattr__(self, "times", tuple(t.tolist()))
        object.__setattr__(self, "displacements", tuple(map(tuple, p.tolist())))

    def displacement(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        tt = np.asarray(self.times)
        p = np.asarray(self.displacements)
        return np.stack([np.interp(t, tt, p[:, k]) for k in range(3)], axis=-1)

    def row(self) -> np.ndarray:
        return np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(len(self.times))])

    def samples(self):
        return np.asarray(self.times), np.asarray(self.displacements)


@dataclass(frozen=True)
class MotionSum(Motion):
    """Motions added together (``p(t) = sum of the parts' p(t)``): shakes one after another
    (each with its own ``start`` and ``duration``) or on top of each other. Sums of sums are
    flattened; ``a + b`` makes one."""

    motions: tuple = ()

    KIND = SUM

    def __post_init__(self):
        flat = []
        for m in self.motions:
            if not isinstance(m, Motion):
                raise ValueError(f"MotionSum takes motions such as tc.Sinusoid(...), got {m!r}")
            flat.extend(m.parts())
        if not flat:
            raise ValueError("MotionSum needs at least one motion")
        object.__setattr__(self, "motions", tuple(flat))

    def parts(self) -> tuple:
        return self.motions

    def displacement(self, t) -> np.ndarray:
        return sum(m.displacement(t) for m in self.motions)

    def row(self) -> np.ndarray:
        raise TypeError("a MotionSum is stored as its parts")


def as_motion(motion, what: str = "motion") -> Motion:
    if not isinstance(motion, Motion):
        raise ValueError(f"{what} must be a motion such as tc.Sinusoid(...), got {motion!r}")
    return motion
