"""How a scene's steps execute on the CPU: serial (one thread, many steps per kernel launch, no
thread-pool dispatch) or parallel (each step a parallel loop over the masses).

On Taichi's CPU backend every parallel loop pays a fixed dispatch cost (tens of microseconds on
the machines we measured), which is more than a whole step of the paper's scenes; large scenes
still gain from several cores. Unless the caller forces a choice, :func:`make_solver` times both
on the scene's own kernels and keeps the faster, so the choice is a measurement, never a guess.
Both give the same bits (forces are gathered in a fixed order), so the choice changes speed only.
On a GPU loops always stay parallel.

A measured choice is kept in the user's cache folder (:mod:`tcement.usercache`), by machine and
scene shape, so later processes compile only the kernel they use. Because it is measured once,
the measurement can be careful: the two candidates are timed in alternation, several rounds of
``MEASURE_S`` each, and the best round of each is compared (a busy machine slows some rounds,
rarely all of them). The parallel kernel is not even compiled when a parallel step could not be
faster: a serial step is shorter than half of one loop dispatch (measured at the same time)
beyond its share of the cores.

A close call is measured again: when the faster mode won by less than ``CLOSE``, the next
processes of that shape on this machine (up to ``MEASUREMENTS`` measurements in all) time both
again, and the best time of each mode over every measurement decides. One measurement taken while
the machine was busy (which slows a parallel step more than a serial one) then does not decide
for good between two modes that are near each other.
"""

from __future__ import annotations

import time

from . import usercache


EXECUTIONS = ("auto", "serial", "parallel")
#: Wall time (s) of one timed round of a candidate, and the rounds of each (alternating).
MEASURE_S = 0.05
ROUNDS = 4
#: A parallel step is not tried when a serial one beyond its share of the cores is below this
#: fraction of one loop dispatch (the probe measures dispatch on near-empty loops, a little more
#: than the step kernel pays: measured 60-90 us against 40 on the 1,600-mass lattice here).
DISPATCH_MARGIN = 0.5
#: A race won by less than this fraction of the faster time is a close call, measured again by
#: later processes until it has been measured MEASUREMENTS times.
CLOSE = 0.10
MEASUREMENTS = 3


def _snapshot(state) -> dict:
    return state.snapshot()


def _restore(state, snap: dict) -> None:
    state.restore(snap)
    state.dirty = True


def _round(solver, state, snap, unit: int, reps: int) -> float:
    """Seconds per step of one timed round of ``reps`` launches from the state ``snap``."""
    _restore(state, snap)
    solver._prepare()  # outside the timing: it refreshes the damped lengths after the restore
    t0 = time.perf_counter()
    solver.advance(unit * reps)
    return (time.perf_counter() - t0) / (unit * reps)


def _reps(solver, state, snap, unit: int) -> int:
    """Launches of ``unit`` steps in a round of about MEASURE_S (the solver is compiled)."""
    _restore(state, snap)
    solver._prepare()
    t0 = time.perf_counter()
    solver.advance(unit)
    return max(1, int(MEASURE_S / max(time.perf_counter() - t0, 1e-7)))


def _time_per_step(solver, state, snap, unit: int) -> float:
    """Seconds per step of ``solver`` alone (best of ROUNDS rounds)."""
    solver.compile()
    reps = _reps(solver, state, snap, unit)
    return min(_round(solver, state, snap, unit, reps) for _ in range(ROUNDS))


def _race(a, b, state, snap, unit: int) -> tuple:
    """Seconds per step of solvers ``a`` and ``b`` timed in alternating rounds (best of each)."""
    ra, rb = _reps(a, state, snap, unit), _reps(b, state, snap, unit)
    ta = tb = float("inf")
    for _ in range(ROUNDS):
        ta = min(ta, _round(a, state, snap, unit, ra))
        tb = min(tb, _round(b, state, snap, unit, rb))
    return ta, tb


_DISPATCH: dict = {}
#: Choices already measured in this process, by scene shape (see _shape_key).
_CHOICES: dict = {}


def _shape_key(builder, precision, steps_per_launch, anchors="shared") -> tuple:
    """What the cost of a step depends on: masses, link entries and types, damping, fatigue,
    driven masses, precision, the environment's parts, steps per launch, the state's anchors and the runtime (a rebuilt
    runtime measures again). From the builder alone (numpy)."""
    from . import runtime
    from .model import Model

    shape = Model.shape_of(builder, precision)
    n, nl, types, damped = shape[1:5]
    tires, driven = shape[6:8]
    c = builder.collisions
    return (runtime.generation(), n, 2 * nl, tuple(types), damped, tires, driven,
            precision, builder.ground is not None, c is not None and c.broad_phase,
            float(builder.radii(c.radius).max()) / c.radius if c is not None else 0.0,
            any(k is not None for _, k, _ in builder.fastened), int(steps_per_launch), anchors)


def dispatch_cost() -> float:
    """Seconds one parallel loop costs on this CPU beyond its work: a kernel of 8 near-empty
    parallel loops over 1,024 elements against an empty kernel (best of 5; measured once per
    Taichi runtime)."""
    import taichi as ti

    from . import runtime

    key = runtime.generation()
    if key in _DISPATCH:
        return _DISPATCH[key]
    probe = ti.field(ti.i32, shape=1024)

    @ti.kernel
    def loops8():
        for _ in ti.static(range(8)):
            for i in range(1024):
                probe[i] += 1

    @ti.kernel
    def empty():
        pass

    def best(k, reps=40):
        k()
        out = float("inf")
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(reps):
                k()
            out = min(out, (time.perf_counter() - t0) / reps)
        return out

    c = max(0.0, (best(loops8) - best(empty)) / 8)
    _DISPATCH[key] = c
    return c


def _reset(solver, capacity) -> None:
    """Forget the measurement: launch counters, the contact grid's state, and any growth of the
    grid it caused (a run then grows it the same way whatever was measured)."""
    for k in solver.launches:
        solver.launches[k] = 0
    if solver.contacts is not None:
        if (solver.env.capacity, solver.env.list_capacity) != capacity:
            solver.regrow(*capacity, keep_counters=False)
        solver.env.grid_growths = 0
        solver.contacts.reset()


def choose(builder, precision, steps_per_launch, arch="cpu", threads=None, execution="auto", anchors="shared"):
    """The execution of a scene when it is known without timing anything (a GPU, a requested
    mode, a thread count, or a choice measured for this shape earlier in this process or on
    this machine): the info dict of :func:`make_solver` (``mode``, ``reason``, ...), else None."""
    if execution not in EXECUTIONS:
        raise ValueError(f"execution must be one of {EXECUTIONS}, got {execution!r}")
    info = {"mode": None, "reason": None, "threads": threads, "arch": arch}
    if arch != "cpu":
        if execution == "serial":
            raise ValueError("execution 'serial' is for the CPU; on a GPU the loops stay parallel")
        info.update(mode="parallel", reason=f"arch {arch}: GPU loops are parallel")
        return info
    if execution != "auto":
        info.update(mode=execution, reason="requested")
        return info
    if threads == 1:
        info.update(mode="serial", reason="threads=1: a parallel loop on one thread only adds its dispatch cost")
        return info
    if threads is not None:
        info.update(mode="parallel", reason=f"threads={threads} requested")
        return info
    key = _shape_key(builder, precision, steps_per_launch, anchors)
    known = _CHOICES.get(key)
    if known is not None:
        info.update(known, reason=known["reason"] + " (measured on this scene's shape earlier in this process)")
        return info
    stored = _stored_choice(_disk_key(key))
    if stored is not None and not close_call(stored):
        info.update(stored, reason=stored["reason"] + " (measured on this machine before: "
                                                      f"{usercache.cache_dir()})")
        _CHOICES[key] = dict(info)
        return info
    return None


def make_solver(model, state, dt, steps_per_launch, builder, arch="cpu", threads=None, execution="auto", info=None):
    """Build the solver of a finalized scene and say how it executes. ``execution``: "auto"
    (``threads=1`` means serial, ``threads>=2`` parallel, otherwise timed), "serial" or
    "parallel"; ``info``: what :func:`choose` already decided. Returns ``(solver, info)``; info
    holds ``mode``, ``reason``, ``threads`` and, when timed, ``serial_us_per_step`` and
    ``parallel_us_per_step``. The state is left exactly as it was given."""
    from .solver import Solver

    gpu = arch != "cpu"

    def build(mode):
        return Solver(model, state, dt, steps_per_launch=steps_per_launch, builder=builder, execution=mode, gpu=gpu)

    if info is None:
        info = choose(builder, model.precision, steps_per_launch, arch, threads, execution, state.anchors)
    if info is not None:
        return build(info["mode"]), info
    info = {"mode": None, "reason": None, "threads": threads, "arch": arch}
    key = _shape_key(builder, model.precision, steps_per_launch, state.anchors)
    disk = _disk_key(key)
    snap = _snapshot(state)
    fused = max(1, int(steps_per_launch))
    ser = build("serial")
    capacity = (ser.env.capacity, ser.env.list_capacity) if ser.contacts is not None else None
    t_ser = _time_per_step(ser, state, snap, fused)
    _restore(state, snap)
    cores = runtime_threads()
    c = dispatch_cost()
    info["dispatch_us_per_loop"] = round(c * 1e6, 2)
    if t_ser * (1.0 - 1.0 / cores) <= DISPATCH_MARGIN * c:
        # A parallel step has at least one parallel loop over the masses: even with a perfect
        # split of the work over the cores it costs t_ser / cores + (a loop dispatch) > t_ser.
        info["serial_us_per_step"] = round(t_ser * 1e6, 2)
        info.update(mode="serial", reason=f"measured: a serial step takes {t_ser * 1e6:.1f} us; a parallel one "
                                          f"cannot beat {t_ser * 1e6 / cores:.1f} us of work on {cores} cores "
                                          f"+ a loop dispatch (~{c * 1e6:.1f} us)")
        keep = ser
    else:
        par = build("parallel")
        par.compile()
        t_ser, t_par = _race(ser, par, state, snap, fused)
        _restore(state, snap)
        prior = _stored_choice(disk)  # a close call measured before: the best of every measurement
        count = 1
        if prior is not None and close_call(prior):
            t_ser = min(t_ser, prior["serial_us_per_step"] * 1e-6)
            t_par = min(t_par, prior["parallel_us_per_step"] * 1e-6)
            count = _measurements(prior) + 1
        info["serial_us_per_step"] = round(t_ser * 1e6, 2)
        info["parallel_us_per_step"] = round(t_par * 1e6, 2)
        info["measurements"] = count
        best_of = f" (best of {count} measurements)" if count > 1 else ""
        if t_ser <= t_par:
            keep, drop = ser, par
            info.update(mode="serial", reason=f"measured: serial {t_ser * 1e6:.1f} us/step against parallel "
                                              f"{t_par * 1e6:.1f}{best_of}")
        else:
            keep, drop = par, ser
            info.update(mode="parallel", reason=f"measured: parallel {t_par * 1e6:.1f} us/step against serial "
                                                f"{t_ser * 1e6:.1f}{best_of}")
        drop.destroy()
    _reset(keep, capacity)
    _CHOICES[key] = dict(info)
    usercache.put(KIND, disk, {k: v for k, v in info.items() if k not in ("threads", "arch")})
    return keep, info


#: The user-cache entries of measured choices (see :mod:`tcement.usercache`).
KIND = "execution"
#: The modules whose code makes the step kernels (with every module of motion/ and environment/):
#: a change to any of them measures the choice again.
CODE_FILES = ("solver.py", "step_funcs.py", "links.py", "model.py", "device_io.py", "fatigue.py", "launch.py")
_SOURCES: list = []


def code_paths() -> list:
    """The files of :data:`CODE_FILES` and every module of motion/ and environment/."""
    from pathlib import Path

    root = Path(__file__).resolve().parent
    return [*(root / f for f in CODE_FILES), *sorted((root / "motion").glob("*.py")),
            *sorted((root / "environment").glob("*.py"))]


def _kernel_sources() -> str:
    """A hash of the code the step's cost depends on (a changed kernel measures again)."""
    if not _SOURCES:
        import hashlib

        h = hashlib.sha256()
        for p in code_paths():
            try:
                h.update(p.read_bytes())
            except OSError:
                pass
        _SOURCES.append(h.hexdigest()[:16])
    return _SOURCES[0]


def _disk_key(key: tuple) -> str:
    """The shape key without the runtime generation, with the runtime's threads and the kernels'
    code: what a choice measured in another process on this machine must match."""
    return "|".join(str(v) for v in key[1:]) + f"|threads={runtime_threads()}|code={_kernel_sources()}"


def close_call(entry: dict) -> bool:
    """Whether a stored choice is a race won by less than CLOSE that has been measured fewer than
    MEASUREMENTS times (the next process of its shape measures it again)."""
    ts, tp = entry.get("serial_us_per_step"), entry.get("parallel_us_per_step")
    if not isinstance(ts, (int, float)) or not isinstance(tp, (int, float)) or min(ts, tp) <= 0:
        return False  # decided without a race (a parallel step could not be faster)
    return _measurements(entry) < MEASUREMENTS and abs(ts - tp) < CLOSE * min(ts, tp)


def _measurements(entry: dict) -> int:
    """How many times a stored choice was measured (1 for entries written before the count was
    kept; _stored_choice refuses an entry whose count is not a positive integer)."""
    return entry.get("measurements", 1)


def _stored_choice(disk: str) -> dict | None:
    got = usercache.get(KIND, disk)
    if (isinstance(got, dict) and got.get("mode") in ("serial", "parallel") and isinstance(got.get("reason"), str)
            and type(got.get("measurements", 1)) is int and got.get("measurements", 1) >= 1):
        return got
    return None


def runtime_threads() -> int:
    """CPU threads Taichi's parallel loops use in the current runtime."""
    import os

    from . import runtime

    cur = runtime.current()
    if cur is not None and cur[1]:
        return int(cur[1])
    return max(1, os.cpu_count() or 1)


__all__ = ["EXECUTIONS", "choose", "make_solver", "dispatch_cost", "runtime_threads", "close_call"]
