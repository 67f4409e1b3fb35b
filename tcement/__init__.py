"""tcement: physical construction and fracture of mass-spring objects (Luciani & Godard 1997).

Names are imported on first use (PEP 562), so ``import tcement`` and the modules that do not
simulate (``tcement.atoms``, ``tcement.config``, ``tcement.cli``) never import Taichi; it is
loaded with the first engine name used (``tcement.Simulation``, ``tcement.run``, ...).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: public name -> the submodule that defines it
_NAMES = {
    "Buffer": "links", "Cement": "links", "ViscoElastic": "links", "ViscoElasticBuffer": "links",
    "SceneBuilder": "builder",
    "Simulation": "simulation", "SimulationBlowUp": "simulation",
    "UnstableTimeStep": "stability",
    "Region": "cement",
    "Fatigue": "fatigue",
    "Sinusoid": "motion", "Samples": "motion", "MotionSum": "motion",
    "DryFriction": "environment",
    "load_config": "config",
    "build_scene": "scenes",
    "viewer": "view", "show": "view",
    "run_scene": "run.scene",
}

__all__ = ["__version__", "atoms", *_NAMES]


def __getattr__(name: str):
    if name in _NAMES:
        value = getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
    elif not name.startswith("__"):
        try:  # a submodule: tcement.atoms, tcement.run, ...
            value = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
