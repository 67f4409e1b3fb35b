"""Compiled scenes kept for the next one of the same shape: a closed simulation's fields and
kernels (a *slot*: its Model, State and Solver) wait here, and the next finalize of a scene of the
same shape in this process (a warm worker's next sweep cell, a second run, the construction
stage of an equal scene) takes that slot with the new scene's values and compiles nothing.

A Taichi kernel is compiled for the fields it reads, so a new set of fields means new kernels
(a second or more each); a scene whose masses, links, link types, damping, environment parts,
contact grid and execution are those of a closed one needs none of that. The shape is everything
the fields' sizes and the kernels' compiled-in choices depend on (:func:`shape_key`); values
(masses, stiffnesses, cement thresholds, dt, gravity, positions) are refilled. A refilled slot
starts from exactly the state of new fields, so results are the same bits either way (tested).

At most ``MAX_FREE`` slots wait; the least recently closed one beyond is freed. A new Taichi
runtime (``ti.init`` again) drops them all (their fields went with the old one).
"""

from __future__ import annotations

from collections import OrderedDict

#: Slots kept waiting for a scene of their shape.
MAX_FREE = 4
_FREE: "OrderedDict[tuple, list]" = OrderedDict()


def shape_key(builder, precision: str, anchors: str, execution: str, steps_per_launch: int, gpu: bool) -> tuple:
    """The shape a scene's slot must have (see the module doc), computed from the builder alone
    (numpy: nothing is allocated). Equal to ``Solver.shape`` of a solver built for it."""
    from . import links as L
    from .environment import Environment
    from .model import Model

    model = Model.shape_of(builder, precision)
    env = Environment.shape_of(builder, L.CEMENT in model[3])
    return (model, anchors, env, execution, int(steps_per_launch), bool(gpu))


def _purge() -> None:
    from . import runtime

    gen = runtime.generation()
    for key in [k for k in _FREE if k[0] != gen]:  # fields freed with their runtime: nothing to destroy
        del _FREE[key]


def _grid_of(shape: tuple):
    """The contact grid part of a slot's shape (None without contacts)."""
    env = shape[2]
    return env[1] if env is not None else None


def fits(have: tuple, want: tuple) -> bool:
    """Whether a slot of shape ``have`` serves a scene of shape ``want``: the same shape, or one
    whose contact grid only grew during its run (more entries per cell or per neighbour list;
    see ``Solver._grow_grid``). A larger capacity changes no result: the lists hold the same
    contacts in the same order, it only spares the growth the new scene would have made."""
    if have == want:
        return True
    gh, gw = _grid_of(have), _grid_of(want)
    if gh is None or gw is None or have[:2] + have[3:] != want[:2] + want[3:] or have[2][0] != want[2][0]:
        return False
    return gh[0] == gw[0] and gh[3:] == gw[3:] and gh[1] >= gw[1] and gh[2] >= gw[2]


def take(shape: tuple):
    """A waiting slot ``(model, state, solver)`` that :func:`fits` ``shape`` (its own shape first,
    then a grown one), or None."""
    from . import runtime

    _purge()
    gen = runtime.generation()
    keys = [(gen, shape)] if (gen, shape) in _FREE else []
    keys += [k for k in reversed(_FREE) if k[0] == gen and k[1] != shape and fits(k[1], shape)]
    if not keys:
        return None
    free = _FREE[keys[0]]
    slot = free.pop()
    if not free:
        del _FREE[keys[0]]
    return slot


def give(model, state, solver) -> None:
    """Keep a closed simulation's slot for a later scene of its shape."""
    from . import runtime

    _purge()
    key = (runtime.generation(), solver.shape)
    _FREE.setdefault(key, []).append((model, state, solver))
    _FREE.move_to_end(key)
    while sum(len(v) for v in _FREE.values()) > MAX_FREE:
        oldest = next(iter(_FREE))
        _destroy(*_FREE[oldest].pop(0))
        if not _FREE[oldest]:
            del _FREE[oldest]


def waiting() -> int:
    """Slots waiting now."""
    _purge()
    return sum(len(v) for v in _FREE.values())


def clear() -> None:
    """Free every waiting slot."""
    _purge()
    while _FREE:
        _, free = _FREE.popitem()
        for slot in free:
            _destroy(*slot)


def _destroy(model, state, solver) -> None:
    solver.destroy()
    state.destroy()
    model.destroy()
