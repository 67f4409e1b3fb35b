"""Steps per kernel launch: how many time steps one launch of the parallel step kernel runs
(unrolled in the kernel, so fewer launches; the compile time grows with it). The serial kernel
loops over any number of steps in one launch and ignores it. Its one default lives here; the
old name ``substeps`` still works, with a one-line deprecation note (it never meant smaller
time steps)."""

from __future__ import annotations

import warnings

#: The default number of time steps fused into one launch of the parallel kernel.
STEPS_PER_LAUNCH = 9
#: The largest accepted (the kernel's code grows with it).
MAX_STEPS_PER_LAUNCH = 32


class TcementDeprecationWarning(FutureWarning):
    """A tcement name that still works under its old spelling, which will go in a later version.
    (A FutureWarning, so Python shows it to users by default.)"""


def deprecated(old: str, new: str, where: str = "", stacklevel: int = 3) -> None:
    """Warn once per call site that ``old`` is now ``new`` (``where``: the file or function)."""
    place = f"{where}: " if where else ""
    warnings.warn(f"{place}'{old}' is now called '{new}' (steps fused into one kernel launch); the old name "
                  "still works for now", TcementDeprecationWarning, stacklevel=stacklevel)


def steps_per_launch(value, substeps, where: str) -> int:
    """The steps per launch from a call that may use the new keyword (``value``, None when not
    given) or the old ``substeps`` (None when not given; warns). Both given: ValueError."""
    if substeps is not None:
        if value is not None:
            raise ValueError(f"{where}: give steps_per_launch or its old name substeps, not both")
        deprecated("substeps", "steps_per_launch", where, stacklevel=4)
        value = substeps
    return STEPS_PER_LAUNCH if value is None else value
