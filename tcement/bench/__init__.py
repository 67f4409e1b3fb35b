"""Benchmarks: ``tcement bench`` / ``python -m tcement.bench`` (not tests: nothing here asserts).

* :mod:`.cli`: the command line and which sections run (its docstring is the ``--help`` text);
* :mod:`.sections`: the sections (core, scaling, precision, scenes, links, vulkan, pile);
* :mod:`.peers`: LAMMPS side by side on the reference lattices;
* :mod:`.cases`: the cases each section runs, one per subprocess (:mod:`.runner`);
* :mod:`.machine`, :mod:`.results`, :mod:`.report`: the machine block, ``bench.json``, and
  report.md with its plots.
"""

from .cli import main

__all__ = ["main"]
