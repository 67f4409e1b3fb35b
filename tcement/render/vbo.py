"""GGUI vertex buffers that a drawing keeps: :class:`VertexBuffer`.

Found here (taichi 1.7.4, lavapipe): ``ti.ui``'s ``canvas.triangles``, ``scene.mesh``,
``scene.lines`` and ``scene.particles`` pack their fields into a new ``np.ndarray`` vertex buffer on
every call, left uninitialised in the slots they do not write (normals and texture coordinates of
lines, the depth of 2D vertices), and GGUI draws from a pointer to it. With a mesh, lines and the
2D background and ground in one frame, the mesh (the solid style's atom surfaces, the ceiling
slab) went missing in some frames and not others once the camera moved between frames: the same
scene and camera drawn twice gave two pictures (a mesh alone with the 2D layer did not). Buffers
made once, every slot written (zero normals where unused, texture coordinates 0, depth 0,
opaque), kept as long as the drawing and drawn through GGUI's own entry points, give the same
picture every time (tested), and spare the copy kernels ``ti.ui`` compiles for each field.
"""

from __future__ import annotations

import numpy as np

#: GGUI's vertex layout: position (3; 2D: x, y, depth 0), normal (3), texture coordinates (2),
#: RGBA colour (4).
STRIDE = 12


class VertexBuffer:
    """``n`` vertices in GGUI's layout, zero where not written, opaque."""

    def __init__(self, n: int):
        self.n = int(n)
        self.vbo = np.zeros((max(self.n, 1), STRIDE), dtype=np.float32)
        self.vbo[:, 11] = 1.0


    def set(self, positions=None, normals=None, colors=None, start: int = 0, radii=None) -> None:
        """Write positions ((k, 3) m, or (k, 2) canvas coordinates), unit normals, RGB colours
        in [0, 1] and particle radii (m) of vertices ``start .. start + k - 1`` (each optional)."""
        if radii is not None:
            self.vbo[start:start + len(radii), 3] = radii
        for arr, a in ((positions, 0), (normals, 3), (colors, 8)):
            if arr is not None:
                arr = np.asarray(arr)
                self.vbo[start:start + len(arr), a:a + arr.shape[1]] = arr

    def clear(self, start: int) -> None:
        """Vertices from ``start`` on: all at the origin (triangles of no area, no pixel)."""
        self.vbo[start:self.n, :11] = 0.0

    def mesh(self, scene, two_sided: bool = False) -> None:
        """Add the buffer as a triangle mesh (three vertices a triangle, per-vertex colours) to
        ``scene`` (a ``window.get_scene()``) for this frame."""
        if self.n:
            from taichi.ui.utils import get_field_info

            scene.scene.mesh(get_field_info(self.vbo), True, get_field_info(None), (0.5, 0.5, 0.5),
                             bool(two_sided), self.n, 0, self.n, 0, False)

    def lines(self, scene, width: float) -> None:
        """Add the buffer as line segments (vertices 2k, 2k + 1; per-vertex colours; ``width``
        pixels) to ``scene`` for this frame."""
        n = self.n - self.n % 2
        if n:
            from taichi.ui.utils import get_field_info

            scene.scene.lines(get_field_info(self.vbo), get_field_info(None), True, (0.5, 0.5, 0.5), float(width),
                              n, 0, n, 0)

    def particles(self, scene, radius: float) -> None:
        """Add the buffer as spheres (per-vertex radii and colours; ``radius`` m where a radius is
        0) to ``scene`` for this frame."""
        if self.n:
            from taichi.ui.utils import get_field_info

            scene.scene.particles(get_field_info(self.vbo), True, True, (0.5, 0.5, 0.5), float(radius), self.n, 0)

    def triangles(self, canvas) -> None:
        """Draw the buffer as 2D triangles (canvas coordinates, per-vertex colours) on ``canvas``."""
        if self.n:
            from taichi.ui.utils import get_field_info

            canvas.canvas.triangles(get_field_info(self.vbo), get_field_info(None), True, (0.5, 0.5, 0.5))
