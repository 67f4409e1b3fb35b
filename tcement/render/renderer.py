"""Offscreen renderer: one Taichi GGUI frame per call, read back as an (H, W, 3) uint8 image.

A :class:`Renderer` is a :class:`~tcement.render.drawing.SceneDrawing` (what is drawn, and how)
drawn into the process's hidden GGUI window (:mod:`.window`) and read back. Rendering uses Vulkan
(Mesa's lavapipe on CPU machines); where it is missing, construction raises
:class:`RenderUnavailable` with a one-line hint.

GGUI facts this relies on (taichi 1.7.4, see docs/architecture.md, Taichi facts):
``show_window=False`` and no ``window.show()``; exactly one ``get_image_buffer_as_numpy()`` per frame; the buffer is
(W, H, 4) float32 with the origin at the bottom left.
"""

from __future__ import annotations

import atexit
import time
import weakref

import numpy as np

from .. import runtime
from .drawing import COLOR_MODES, STYLES, SceneDrawing, check_picture
from .vulkan import RenderUnavailable, rendering_available
from .window import SharedWindow

__all__ = ["Renderer", "STYLES", "COLOR_MODES", "to_uint8"]

_LIVE: "weakref.WeakSet[Renderer]" = weakref.WeakSet()


@atexit.register
def _close_all() -> None:  # before Taichi's own exit handlers (registered earlier, run later)
    for r in list(_LIVE):
        try:
            r.close()
        except Exception:
            pass
    SharedWindow.close_all()


def to_uint8(buf: np.ndarray) -> np.ndarray:
    """GGUI's (W, H, 4) float32 bottom-left buffer -> (H, W, 3) uint8, top-left origin.

    The flip and transpose move whole RGBA pixels (one uint32 each), about 3x faster than
    moving float channels."""
    w, h = buf.shape[0], buf.shape[1]
    src = buf if (buf.flags.writeable and buf.flags.c_contiguous and buf.dtype == np.float32) \
        else np.array(buf, dtype=np.float32, order="C")
    np.multiply(src, 255.0, out=src)
    src += 0.5
    np.clip(src, 0.0, 255.0, out=src)
    px = src.astype(np.uint8).view(np.uint32).reshape(w, h)
    rgba = np.ascontiguousarray(px.T[::-1]).view(np.uint8).reshape(h, w, 4)
    return np.ascontiguousarray(rgba[..., :3])


class Renderer:
    """Offscreen renderer of one scene: takes the arguments of
    :class:`~tcement.render.drawing.SceneDrawing` (sim, width, height, style, camera and the
    options documented there) and draws it into the process's hidden GGUI window.

    GGUI holds one window per process (:mod:`.window`): renderers of the same size share it, one
    of another size reopens it at its size (so renderers of any sizes may be open at once, as a
    notebook re-running a cell leaves them); opening one while a viewer's window is open raises
    RuntimeError. Close renderers (``close()`` or ``with``). The first frame of a renderer
    compiles GGUI's copy kernels (~1 s on CPU).
    """

    def __init__(self, sim, width: int = 1280, height: int = 720, style: str = "lines", camera=None, **options):
        check_picture(width, height, style, options.get("color_by", "atom"))
        ok, msg = rendering_available()
        if not ok:
            raise RenderUnavailable(msg)
        if runtime.current() is None:
            raise RuntimeError("Taichi is not initialised: build the simulation (finalize) before its Renderer")
        self._window = None
        self._win = None
        self.drawing = SceneDrawing(sim, width, height, style, camera, **options)
        self._size = (self.drawing.width, self.drawing.height)
        try:
            self._use_window(SharedWindow.acquire(self._size))
        except BaseException:
            self.drawing.close()
            raise
        _LIVE.add(self)
        self.timings: list[dict] = []
        self.frames = 0

    # what the drawing knows, read through the renderer
    width = property(lambda self: self.drawing.width)
    height = property(lambda self: self.drawing.height)
    style = property(lambda self: self.drawing.style)
    camera = property(lambda self: self.drawing.camera)
    radius = property(lambda self: self.drawing.radius)
    hidden = property(lambda self: self.drawing.hidden)
    ground_height = property(lambda self: self.drawing.ground_height)
    model = property(lambda self: self.drawing.model)
    builder = property(lambda self: self.drawing.builder)
    n = property(lambda self: self.drawing.n)
    nl = property(lambda self: self.drawing.nl)

    @property
    def color_by(self) -> str:
        return self.drawing.color_by

    @color_by.setter
    def color_by(self, mode: str) -> None:
        self.drawing.color_by = mode

    def _use_window(self, entry) -> None:
        self._win = entry
        self._window, self._canvas, self._scene = entry["window"], entry["canvas"], entry["scene"]

    def _check_alive(self) -> None:
        if self._window is None:
            raise RuntimeError("this Renderer is closed")
        if self.drawing._generation != runtime.generation():
            raise RuntimeError("Taichi was re-initialised after this Renderer was built; build it again")

    def render(self, sim=None, *, positions=None, link_states=None, mass_colors=None,
               fragment_of_atom=None, fragments=None) -> np.ndarray:
        """Draw one frame of ``sim`` (default: the one given at construction; a Simulation or a
        State) and return it as an (H, W, 3) uint8 array, origin top-left. ``positions`` (N, 3) m
        and ``link_states`` (l,) override what is read from ``sim``; ``mass_colors`` /
        ``fragment_of_atom`` / ``fragments`` (lists of atom ids, as ``sim.fragments()``) recolour
        this frame."""
        self._check_alive()
        t0 = time.perf_counter()
        self.drawing.update(sim, positions=positions, link_states=link_states, mass_colors=mass_colors,
                            fragment_of_atom=fragment_of_atom, fragments=fragments)
        t1 = time.perf_counter()
        if SharedWindow.entry is not self._win:  # a renderer of another size drew since: back to ours
            self._use_window(SharedWindow.use(self._size))
        self.drawing.draw(self._canvas, self._scene)
        t2 = time.perf_counter()
        buf = self._window.get_image_buffer_as_numpy()  # the one read-back of this frame
        t3 = time.perf_counter()
        img = to_uint8(buf)
        t4 = time.perf_counter()
        self.frames += 1
        self.timings.append({"upload": t1 - t0, "submit": t2 - t1, "readback": t3 - t2, "convert": t4 - t3,
                             "total": t4 - t0})
        if len(self.timings) > 1000:
            del self.timings[:500]
        return img

    # ------------------------------------------------------------------ helpers for users/tests
    def project(self, points):
        """Pixel coordinates (px, py, depth) of world points under this renderer's camera."""
        return self.drawing.project(points)

    def timing_summary(self) -> dict:
        """Mean seconds per frame of each part (upload, submit, readback, convert, total)."""
        if not self.timings:
            return {}
        keys = self.timings[0].keys()
        return {k: float(np.mean([t[k] for t in self.timings])) for k in keys}

    def close(self) -> None:
        """Release the GGUI window (destroyed with its last renderer) and free the vertex fields."""
        if getattr(self, "_window", None) is None:
            return
        try:
            self.drawing.close()
        finally:
            self._window = None
            _LIVE.discard(self)
            self._win = None
            SharedWindow.release(self._size)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
