"""Is there a display a window can open on? Checked before Taichi is imported (numpy-free).

GGUI opens its windows through GLFW on X11 (a Wayland desktop runs it through XWayland), and when
GLFW cannot reach the X server the process exits without a word, so the display is checked here
first: the variables, then a real connection to the X server (libX11, which GLFW itself loads).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

#: What to do without a display (the end of :class:`NoDisplay`'s message).
FRAMES_HINT = ("to get pictures without one, render offscreen: `tcement run CONFIG` writes PNG frames and an MP4, "
               "`tcement run CONFIG --frame T` one still at T s; or start a virtual display with "
               "`xvfb-run -a tcement view CONFIG`")


class NoDisplay(RuntimeError):
    """No display to open a window on; the message says in one line why and how to get frames instead."""


def _libx11():
    for name in ("libX11.so.6", ctypes.util.find_library("X11") or ""):
        if not name:
            continue
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    return None


def check_display() -> str:
    """The X display name a window will open on; raises :class:`NoDisplay` when there is none or
    it cannot be reached."""
    x = os.environ.get("DISPLAY", "")
    wayland = os.environ.get("WAYLAND_DISPLAY", "")
    if not x and not wayland:
        raise NoDisplay(f"needs a display: neither DISPLAY nor WAYLAND_DISPLAY is set; {FRAMES_HINT}")
    if not x:
        raise NoDisplay(f"WAYLAND_DISPLAY is set but not DISPLAY: GGUI's windows need X11 (XWayland); "
                        f"{FRAMES_HINT}")
    lib = _libx11()
    if lib is None:
        raise NoDisplay(f"DISPLAY={x} but libX11 is not installed (apt-get install libx11-6); {FRAMES_HINT}")
    lib.XOpenDisplay.restype = ctypes.c_void_p
    lib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    lib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    dpy = lib.XOpenDisplay(x.encode())
    if not dpy:
        raise NoDisplay(f"cannot open the display DISPLAY={x} (no X server there, or no access to it); {FRAMES_HINT}")
    lib.XCloseDisplay(dpy)
    return x
