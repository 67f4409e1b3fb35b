"""Freeing Taichi field trees without throwing away every compiled kernel.

In Taichi 1.7.4, ``SNodeTree.destroy()`` clears the compiled kernels of the whole program, not
only those that read the freed fields (it cannot tell which do): after any field tree is freed,
the next launch of every kernel compiles it again (the Python front end, then the offline
cache's load, about a second for the step kernel of a paper scene on the 2-core machine). So a
renderer closed at the end of a sweep cell, a contact grid that grew, or the execution choice's
dropped candidate made a warm worker's next cell compile its step kernels again, although its
slot (:mod:`tcement.slots`) kept them.

Trees are therefore not freed one by one: :func:`release` queues a tree, and the queue is freed
in one go (one recompile for all of them) once it holds more than ``MAX_PENDING`` trees or
``MAX_PENDING_BYTES`` of fields (as far as the callers know their sizes), or at :func:`flush`.
A queued tree keeps its memory until then; a new Taichi runtime frees it with the old program.
"""

from __future__ import annotations

#: Trees waiting to be freed, and their known size (bytes) in all.
MAX_PENDING = 64
MAX_PENDING_BYTES = 256 * 2**20
_PENDING: list = []
_BYTES = [0]


def release(tree, nbytes: int = 0) -> None:
    """Free ``tree`` (a ``ti.FieldsBuilder().finalize()`` result) later, with others. ``nbytes``:
    its fields' size if known."""
    if tree is None:
        return
    _PENDING.append(tree)
    _BYTES[0] += int(nbytes)
    if len(_PENDING) > MAX_PENDING or _BYTES[0] > MAX_PENDING_BYTES:
        flush()


def nbytes_of(owner) -> int:
    """An upper bound of the bytes of the fields ``owner`` holds as attributes (8 per element)."""
    from taichi.lang.field import Field

    total = 0
    for v in vars(owner).values():
        if isinstance(v, Field):
            size = 1
            for d in v.shape:
                size *= int(d)
            total += 8 * size * int(getattr(v, "n", 1) or 1) * int(getattr(v, "m", 1) or 1)
    return total


def pending() -> int:
    """Trees queued now."""
    return len(_PENDING)


def flush() -> None:
    """Free every queued tree now (the compiled kernels go with the first, as Taichi does)."""
    while _PENDING:
        tree = _PENDING.pop()
        if not getattr(tree, "destroyed", False):
            tree.destroy()  # a tree of an earlier runtime returns at once: its program is gone
    _BYTES[0] = 0
