"""Errors of ``tcement export`` and the check for the optional ``export`` extra."""

from __future__ import annotations

import importlib


class ExportError(ValueError):
    """Bad input to an export (no trajectory, a frame range outside it, an existing output without
    force, an unknown format) or a missing optional package: a one-line message; the CLI exits 2."""


#: What each format needs from the ``export`` extra: (module to import, PyPI package).
NEEDS = {"usd": ("pxr", "usd-core"), "vtk": ("vtkmodules", "vtk")}


def require(fmt: str):
    """Import the library behind ``fmt`` ("usd", "vtk"), or raise ExportError naming the extra."""
    mod, pkg = NEEDS[fmt]
    try:
        return importlib.import_module(mod)
    except ImportError:
        raise ExportError(f"--to {fmt} needs the optional extra 'export' ({pkg}): pip install 'tcement[export]' "
                          f"(or pip install {pkg})") from None
