"""Offscreen rendering of tcement scenes with Taichi GGUI (Vulkan; Mesa lavapipe on CPUs).

``Renderer(sim, width, height, style, camera).render(sim)`` gives an (H, W, 3) uint8 frame;
:class:`SceneDrawing` is what a frame draws, for any GGUI canvas (the viewer's window too);
:func:`rendering_available` says whether Vulkan is there (and how to get it when it is not);
:class:`RenderUnavailable` is what the renderer raises instead of crashing.
"""

from .camera import Camera, auto_camera, camera_from, project, projected_radius  # noqa: F401
from .colors import PALETTE, cement_colors, cement_zone, palette_colors  # noqa: F401
from .drawing import COLOR_MODES, STYLES, SceneDrawing  # noqa: F401
from .renderer import Renderer, to_uint8  # noqa: F401
from .vulkan import INSTALL_HINT, RenderUnavailable, rendering_available  # noqa: F401

__all__ = ["Renderer", "SceneDrawing", "COLOR_MODES", "to_uint8", "RenderUnavailable", "rendering_available", "Camera", "auto_camera", "camera_from",
           "project", "projected_radius", "PALETTE", "palette_colors", "cement_colors", "cement_zone", "STYLES",
           "INSTALL_HINT"]
