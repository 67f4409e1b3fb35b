"""When a run samples its frames: the time steps between two frames and the frames up to a time.

Every frame of ``tcement run`` (a row of metrics.csv, a PNG, a frame of the MP4) comes after a whole
number of time steps since the release; ``tcement view`` steps to the same frames (its ``.`` key,
``--until``) so that what it shows can be compared with the run's pictures.
"""

from __future__ import annotations

import math


def steps_per_frame(fps: float, dt: float) -> int:
    """Time steps between two frames sampled at ``fps`` frames per second with steps of ``dt`` s
    (at least one)."""
    return max(1, int(round(1.0 / (fps * dt))))


def frames_until(t: float, frame_dt: float) -> int:
    """Frames of ``frame_dt`` seconds a run computes to reach ``t`` s after the release (rounded up:
    the last frame is at or just after ``t``)."""
    return int(math.ceil(t / frame_dt - 1e-9))


def frame_schedule(cfg, until: float | None = None) -> tuple[int, float, int]:
    """(steps per frame, frame interval in s, number of frames after the release) of a run of
    ``cfg`` that stops at ``simulation.duration`` or at ``until`` s when that comes first."""
    s = cfg.simulation
    spf = steps_per_frame(cfg.output.fps, s.dt)
    frame_dt = spf * s.dt
    end_t = s.duration if until is None else min(s.duration, until)
    return spf, frame_dt, frames_until(end_t, frame_dt)
