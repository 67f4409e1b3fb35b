"""Offscreen rendering of tcement scenes with Taichi GGUI (Vulkan; Mesa lavapipe on CPUs).

``Renderer(sim, width, height, style, camera).render(sim)`` gives an (H, W, 3) uint8 frame;
:class:`SceneDrawing` is what a frame draws, for any GGUI canvas (the viewer's window too);
:func:`rendering_available` says whether Vulkan is there (and how to get it when it is not);
:class:`RenderUnavailable` is what the renderer raises instead of crashing; :class:`Framing` is the
camera rule of a run (every visible mass of every frame in the picture).

Names are imported on first use (PEP 562): the numpy-only modules (:mod:`.camera`, :mod:`.colors`,
:mod:`.geometry`, :mod:`.framing`, :mod:`.ceiling`) load without Taichi, so an export or a camera
computation does not start it.
"""

from __future__ import annotations

import importlib

#: public name -> the submodule that defines it
_NAMES = {
    "Renderer": "renderer", "to_uint8": "renderer",
    "SceneDrawing": "drawing", "COLOR_MODES": "drawing", "STYLES": "drawing",
    "RenderUnavailable": "vulkan", "rendering_available": "vulkan", "INSTALL_HINT": "vulkan",
    "Camera": "camera", "auto_camera": "camera", "camera_from": "camera", "project": "camera",
    "projected_radius": "camera",
    "Framing": "framing",
    "PALETTE": "colors", "palette_colors": "colors", "cement_colors": "colors", "cement_zone": "colors",
}

__all__ = list(_NAMES)


def __getattr__(name: str):
    if name not in _NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
