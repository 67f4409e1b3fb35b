"""The process's one GGUI window: the hidden one the offscreen renderers share, or the visible one
of a viewer (:mod:`tcement.view`).

GGUI cannot hold two windows: with two open, destroying either one crashes the process (segfault)
at the next use of the other or at exit. So offscreen renderers of one size share a hidden window
(each frame is drawn and read back within one ``render`` call, so sharing is safe), a renderer of
another size must wait until the others are closed, and a viewer's visible window excludes both.
Dear ImGui writes ``imgui.ini`` into the working directory when a window goes (at destroy, or at
exit for a window never destroyed), so windows are destroyed from a scratch directory.
"""

from __future__ import annotations

import os
import tempfile

import taichi as ti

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

    entry = None  # dict(window, canvas, scene, size, users) of the hidden window
    visible = None  # the visible window's owner (a description string) while one is open

    @classmethod
    def acquire(cls, size):
        """The hidden window of ``size`` (width, height), opened on first use; counted."""
        if cls.visible is not None:
            raise RuntimeError(f"{cls.visible} is open; GGUI allows one window per process, so close it "
                               "before rendering offscreen")
        e = cls.entry
        if e is not None:
            if e["size"] == size:
                e["users"] += 1
                return e
            raise RuntimeError(
                f"a Renderer of {e['size'][0]}x{e['size'][1]} pixels is open; GGUI allows one window per "
                f"process, so close() it before opening one of {size[0]}x{size[1]}")
        try:
            window = ti.ui.Window("tcement", size, show_window=False, vsync=False)
            canvas, scene = window.get_canvas(), window.get_scene()
        except Exception as err:  # GGUI raises RuntimeError("Vulkan must be available for GGUI") etc.
            raise RenderUnavailable(
                f"rendering disabled: GGUI could not open an offscreen window ({err}); {INSTALL_HINT}") from None
        cls.entry = {"window": window, "canvas": canvas, "scene": scene, "size": size, "users": 1}
        return cls.entry

    @classmethod
    def release(cls, e) -> None:
        if e is None or cls.entry is not e:
            return
        e["users"] -= 1
        if e["users"] <= 0:
            cls.entry = None
            destroy_window(e["window"])

    @classmethod
    def open_visible(cls, title: str, size, owner: str):
        """A visible window (for a viewer): (window, canvas, scene). Raises RuntimeError while an
        offscreen renderer or another viewer holds the process's window."""
        if cls.visible is not None:
            raise RuntimeError(f"{cls.visible} is open; GGUI allows one window per process, so close it first")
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
        if cls.entry is not None:
            cls.entry["users"] = 1
            cls.release(cls.entry)
