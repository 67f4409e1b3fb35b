"""The process's one GGUI window: the hidden one the offscreen renderers share, or the visible one
of a viewer (:mod:`tcement.view`).

GGUI cannot hold two windows: with two open, destroying either one crashes the process (segfault)
at the next use of the other or at exit; closing a window and opening one of another size works.
So offscreen renderers of one size share a hidden window (each frame is drawn and read back within
one ``render`` call, so sharing is safe); a renderer of another size closes it and opens one of its
own size, and a renderer finding the window at another size when it draws opens one of its size
again (:meth:`SharedWindow.use`): renderers of any sizes may be open at once, as a notebook that
re-runs a cell leaves them, each switch of size costing a window's opening. A viewer's visible
window excludes the hidden one.

The hidden window outlives its last renderer: it stays open, idle, for the next renderer of its
size in this process (a warm sweep worker's next cell, a second ``tc.run_scene``, a notebook cell
run again), which then draws with the window's Vulkan set-up and GGUI's pipelines as they are
instead of opening a window and building them again (on lavapipe that is most of a still's cost
beyond its drawing: about 0.1 s on the 2-core machine). It is closed when a renderer of another
size or a viewer needs the window, when Taichi is initialised again (a GGUI window holds the
program it was opened with), and at exit.
Dear ImGui writes ``imgui.ini`` into the working directory when a window goes (at destroy, or at
exit for a window never destroyed), so windows are destroyed from a scratch directory.
"""

from __future__ import annotations

import os
import tempfile

import taichi as ti

from .. import runtime
from .vulkan import INSTALL_HINT, RenderUnavailable


def destroy_window(window) -> None:
    """Destroy a GGUI window from a scratch working directory (for ImGui's ``imgui.ini``)."""
    try:
        old = os.getcwd()
    except OSError:
        old = None
    with tempfile.TemporaryDirectory(prefix="tcement-ggui-") as scratch:
        os.chdir(scratch)
        try:
            window.destroy()
        finally:
            if old is not None:
                os.chdir(old)


class SharedWindow:
    """Ownership of the process's GGUI window (class-level state: there is one per process)."""

    entry = None  # dict(window, canvas, scene, size) of the hidden window
    users: dict = {}  # (width, height) -> open renderers of that size
    opened = 0  # hidden windows opened in this process
    visible = None  # the visible window's owner (a description string) while one is open

    @classmethod
    def acquire(cls, size):
        """A renderer of ``size`` (width, height) starts: the hidden window, made that size; counted."""
        size = (int(size[0]), int(size[1]))
        e = cls.use(size)
        cls.users[size] = cls.users.get(size, 0) + 1
        return e

    @classmethod
    def use(cls, size):
        """The hidden window, of ``size``: the open one, or a new one of that size after closing
        the one of another size."""
        if cls.visible is not None:
            raise RuntimeError(f"{cls.visible} is open; GGUI allows one window per process, so close it "
                               "before rendering offscreen")
        size = (int(size[0]), int(size[1]))
        e = cls.entry
        if e is not None and e["size"] == size and e["generation"] == runtime.generation():
            return e
        if e is not None:
            cls.entry = None
            destroy_window(e["window"])
        try:
            window = ti.ui.Window("tcement", size, show_window=False, vsync=False)
            canvas, scene = window.get_canvas(), window.get_scene()
        except Exception as err:  # GGUI raises RuntimeError("Vulkan must be available for GGUI") etc.
            raise RenderUnavailable(
                f"rendering disabled: GGUI could not open an offscreen window ({err}); {INSTALL_HINT}") from None
        cls.entry = {"window": window, "canvas": canvas, "scene": scene, "size": size,
                     "generation": runtime.generation()}
        cls.opened += 1
        return cls.entry

    @classmethod
    def release(cls, size) -> None:
        """A renderer of ``size`` closes; the hidden window stays open for the next one (see the
        module doc)."""
        size = (int(size[0]), int(size[1]))
        if cls.users.get(size, 0) > 0:
            cls.users[size] -= 1
            if not cls.users[size]:
                del cls.users[size]

    @classmethod
    def idle(cls) -> bool:
        """The hidden window is open and no renderer uses it."""
        return cls.entry is not None and not cls.users

    @classmethod
    def close_idle(cls) -> None:
        """Close the hidden window if no renderer uses it."""
        if cls.idle():
            e, cls.entry = cls.entry, None
            destroy_window(e["window"])

    @classmethod
    def open_visible(cls, title: str, size, owner: str):
        """A visible window (for a viewer): (window, canvas, scene). Raises RuntimeError while an
        offscreen renderer or another viewer holds the process's window."""
        if cls.visible is not None:
            raise RuntimeError(f"{cls.visible} is open; GGUI allows one window per process, so close it first")
        cls.close_idle()
        if cls.entry is not None:
            w, h = cls.entry["size"]
            raise RuntimeError(f"an offscreen Renderer of {w}x{h} pixels is open; GGUI allows one window per "
                               "process, so close() it before opening a viewer")
        window = ti.ui.Window(title, tuple(int(v) for v in size), show_window=True, vsync=False)
        cls.visible = owner
        return window, window.get_canvas(), window.get_scene()

    @classmethod
    def close_visible(cls, window) -> None:
        cls.visible = None
        destroy_window(window)

    @classmethod
    def close_all(cls) -> None:
        cls.users.clear()
        e, cls.entry = cls.entry, None
        if e is not None:
            destroy_window(e["window"])
