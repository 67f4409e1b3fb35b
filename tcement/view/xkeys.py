"""The keys GGUI does not report, read from the X server: ``.``, ``+`` and ``-``.

Taichi 1.7.4's GGUI names letters, digits-free special keys (space, escape, arrows, ...) and the
mouse buttons only: a key it has no name for is dropped inside its GLFW callback. The viewer's
keys ``.`` (one frame), ``+`` and ``-`` (time scale) are among them, so a second connection to the
X server listens to the key presses of the viewer's window (X lets several clients select key
events on one window; the button events, which only one client may select, are left to GLFW).
Without X (or libX11) this is off and the arrow keys stand in: Right for ``.``, Up and Down for
``+`` and ``-``.
"""

from __future__ import annotations

import ctypes
import os

from .display import _libx11

KEY_PRESS = 2
KEY_PRESS_MASK = 1
#: keysym -> the viewer's key name
KEYSYMS = {0x2E: ".", 0xFFAE: ".",  # period, KP_Decimal
           0x2B: "+", 0x3D: "+", 0xFFAB: "+",  # plus, equal (+ without shift), KP_Add
           0x2D: "-", 0x5F: "-", 0xFFAD: "-"}  # minus, underscore, KP_Subtract


class _XKeyEvent(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("serial", ctypes.c_ulong), ("send_event", ctypes.c_int),
                ("display", ctypes.c_void_p), ("window", ctypes.c_ulong), ("root", ctypes.c_ulong),
                ("subwindow", ctypes.c_ulong), ("time", ctypes.c_ulong), ("x", ctypes.c_int), ("y", ctypes.c_int),
                ("x_root", ctypes.c_int), ("y_root", ctypes.c_int), ("state", ctypes.c_uint),
                ("keycode", ctypes.c_uint), ("same_screen", ctypes.c_int)]


class _XEvent(ctypes.Union):
    _fields_ = [("type", ctypes.c_int), ("xkey", _XKeyEvent), ("pad", ctypes.c_long * 24)]


_ERROR_HANDLER = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)


@_ERROR_HANDLER
def _ignore_x_error(display, event):  # a window that went away between two calls: not fatal
    return 0


class XKeys:
    """Key presses of this process's window titled ``title`` (found by its ``_NET_WM_PID``), read
    without blocking by :meth:`poll`. ``available`` is False where X cannot be used."""

    def __init__(self, title: str):
        self.title = title.encode()
        self.available = False
        self.window = None
        self._tries = 0
        self._lib = _libx11()
        self._dpy = None
        if self._lib is None or not os.environ.get("DISPLAY"):
            return
        lib = self._lib
        lib.XOpenDisplay.restype = ctypes.c_void_p
        lib.XOpenDisplay.argtypes = [ctypes.c_char_p]
        lib.XDefaultRootWindow.restype = ctypes.c_ulong
        lib.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
        lib.XQueryTree.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(ctypes.c_ulong),
                                   ctypes.POINTER(ctypes.c_ulong), ctypes.POINTER(ctypes.POINTER(ctypes.c_ulong)),
                                   ctypes.POINTER(ctypes.c_uint)]
        lib.XInternAtom.restype = ctypes.c_ulong
        lib.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
        lib.XGetWindowProperty.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_long,
                                           ctypes.c_long, ctypes.c_int, ctypes.c_ulong,
                                           ctypes.POINTER(ctypes.c_ulong), ctypes.POINTER(ctypes.c_int),
                                           ctypes.POINTER(ctypes.c_ulong), ctypes.POINTER(ctypes.c_ulong),
                                           ctypes.POINTER(ctypes.c_void_p)]
        lib.XFree.argtypes = [ctypes.c_void_p]
        lib.XSelectInput.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_long]
        lib.XPending.argtypes = [ctypes.c_void_p]
        lib.XNextEvent.argtypes = [ctypes.c_void_p, ctypes.POINTER(_XEvent)]
        lib.XLookupKeysym.restype = ctypes.c_ulong
        lib.XLookupKeysym.argtypes = [ctypes.POINTER(_XKeyEvent), ctypes.c_int]
        lib.XLookupString.argtypes = [ctypes.POINTER(_XKeyEvent), ctypes.c_char_p, ctypes.c_int,
                                      ctypes.POINTER(ctypes.c_ulong), ctypes.c_void_p]
        lib.XCloseDisplay.argtypes = [ctypes.c_void_p]
        lib.XSync.argtypes = [ctypes.c_void_p, ctypes.c_int]
        lib.XSetErrorHandler(_ignore_x_error)
        self._dpy = lib.XOpenDisplay(None)
        if self._dpy:
            self.available = True
            self._pid_atom = lib.XInternAtom(self._dpy, b"_NET_WM_PID", 0)

    def _pid_of(self, win) -> int | None:
        lib = self._lib
        actual_type, actual_format = ctypes.c_ulong(), ctypes.c_int()
        nitems, after, data = ctypes.c_ulong(), ctypes.c_ulong(), ctypes.c_void_p()
        ok = lib.XGetWindowProperty(self._dpy, win, self._pid_atom, 0, 1, 0, 0, ctypes.byref(actual_type),
                                    ctypes.byref(actual_format), ctypes.byref(nitems), ctypes.byref(after),
                                    ctypes.byref(data))
        pid = None
        if ok == 0 and data.value:
            if nitems.value:
                pid = int(ctypes.cast(data, ctypes.POINTER(ctypes.c_ulong))[0])
            lib.XFree(data)
        return pid

    def _find(self, win, depth: int = 0):
        """This process's window under ``win`` (a window manager may have reparented it)."""
        if depth > 0 and self._pid_of(win) == os.getpid():
            return win
        if depth >= 4:
            return None
        lib = self._lib
        root, parent = ctypes.c_ulong(), ctypes.c_ulong()
        children, n = ctypes.POINTER(ctypes.c_ulong)(), ctypes.c_uint()
        if not lib.XQueryTree(self._dpy, win, ctypes.byref(root), ctypes.byref(parent), ctypes.byref(children),
                              ctypes.byref(n)):
            return None
        try:
            kids = [children[i] for i in range(n.value)]
        finally:
            if children:
                lib.XFree(children)
        for k in reversed(kids):  # the newest on top
            got = self._find(k, depth + 1)
            if got is not None:
                return got
        return None

    def _attach(self) -> None:
        if self.window is not None or not self.available or self._tries > 200:
            return
        self._tries += 1
        win = self._find(self._lib.XDefaultRootWindow(self._dpy))
        if win is not None:
            self._lib.XSelectInput(self._dpy, win, KEY_PRESS_MASK)
            self._lib.XSync(self._dpy, 0)
            self.window = win

    def poll(self) -> list[str]:
        """The viewer keys (".", "+", "-") pressed since the last call, in order."""
        if not self.available:
            return []
        self._attach()
        if self.window is None:
            return []
        lib, out, ev = self._lib, [], _XEvent()
        while lib.XPending(self._dpy):
            lib.XNextEvent(self._dpy, ctypes.byref(ev))
            if ev.type != KEY_PRESS:
                continue
            keysym = ctypes.c_ulong()
            buf = ctypes.create_string_buffer(8)
            lib.XLookupString(ctypes.byref(ev.xkey), buf, 8, ctypes.byref(keysym), None)
            name = KEYSYMS.get(int(keysym.value))
            if name is not None:
                out.append(name)
        return out

    def close(self) -> None:
        if self._dpy:
            self._lib.XCloseDisplay(self._dpy)
        self._dpy = None
        self.available = False
