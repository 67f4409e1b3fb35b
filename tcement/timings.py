"""Where a run's wall time goes: named phases timed with ``perf_counter`` and summed
(:class:`Timings`), and how long the process ran before the run began (:func:`process_age`).

``summary.json`` reports them under ``timings`` (seconds): ``startup_s`` (interpreter start and
imports up to the run), ``scene_s`` (the scene built in numpy: atoms, cement, the time-step
bound), ``compile_s`` (Taichi fields, their uploads and the step kernels, the execution choice,
and the model rebuilt after settling), ``settle_s`` (the construction stage's steps),
``stepping_s``, ``measures_s`` (the per-frame measures), ``render_s``, ``encode_s`` (PNG and MP4),
``trajectory_s``, ``outputs_s`` (metrics, breaks, final state, summary, checkpoints), ``plots_s``,
and ``other_s``, the rest of the run's wall time.
"""

from __future__ import annotations

import os
import time
from contextlib import contextmanager

#: The phases in the order summary.json lists them (``other`` is computed).
PHASES = ("startup", "scene", "compile", "settle", "stepping", "measures", "render", "encode", "trajectory",
          "outputs", "plots")


class Timings:
    """Seconds spent in named phases; a phase entered several times adds up."""

    def __init__(self):
        self.seconds: dict[str, float] = {}

    def add(self, name: str, seconds: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + float(seconds)

    @contextmanager
    def phase(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - t0)

    def get(self, name: str) -> float:
        return self.seconds.get(name, 0.0)

    def report(self, wall: float | None = None) -> dict:
        """``{phase}_s`` for every phase (0.0 when not entered; ``startup_s`` None when unknown),
        and ``other_s``: ``wall`` minus the phases after start-up."""
        out = {}
        for name in PHASES:
            v = self.seconds.get(name)
            out[f"{name}_s"] = (None if name == "startup" else 0.0) if v is None else round(v, 6)
        for name in sorted(set(self.seconds) - set(PHASES)):
            out[f"{name}_s"] = round(self.seconds[name], 6)
        if wall is not None:
            inner = sum(v for k, v in self.seconds.items() if k != "startup")
            out["other_s"] = round(max(0.0, wall - inner), 6)
        return out


def process_age() -> float | None:
    """Seconds since this process started (Linux: from /proc; None elsewhere)."""
    try:
        with open("/proc/self/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        start_ticks = int(fields[19])  # field 22 of stat(5), counted after the ")" of the name
        with open("/proc/uptime") as fh:
            uptime = float(fh.read().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return None


_STARTED = False


def startup_seconds() -> float | None:
    """The process's age on the first call in a process (its start-up: the interpreter, the
    imports, the command line), 0.0 on later calls (a second run in a warm process starts at
    once); None where the age is unknown."""
    global _STARTED
    if _STARTED:
        return 0.0
    _STARTED = True
    return process_age()
