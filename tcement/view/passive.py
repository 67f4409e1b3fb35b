"""A passive viewer a script drives: ``v = tc.viewer(sim)``, then ``v.sync()`` after each of its own
``sim.step(...)``; ``v.is_running()`` turns False when the window is closed (ESC or its close
button); ``v.close()``, or ``with tc.viewer(sim) as v:``.

The script owns the simulation: the viewer never steps it. SPACE in the window holds the script in
its next ``sync()`` until SPACE is pressed again (``.`` lets one ``sync()`` through), ``+`` and ``-``
change the time scale that ``realtime=True`` paces the script to (``sync()`` waits so simulated time
runs no faster than scale x wall time); L, O, C, F, S, V, H work as in ``tcement view``; R is the
script's business (the panel says so).
"""

from __future__ import annotations

import time

from .pacing import Pacer, scale_text
from .window import ViewerWindow


class Viewer:
    """Passive viewer of ``sim`` (see the module docstring). width, height (pixels), style, camera,
    color_by: the picture, as for :class:`tcement.render.Renderer`; realtime, scale: pacing; title,
    save_dir (where S and V write; default ``renders/view``), name (their file stem), log: for the
    window."""

    def __init__(self, sim, *, width: int = 1280, height: int = 720, style: str = "lines", camera=None,
                 color_by: str = "atom", realtime: bool = False, scale: float = 1.0, title: str = "tcement viewer",
                 save_dir=None, name: str = "viewer", log=None, **picture):
        self.sim = sim
        pic = {"width": width, "height": height, "style": style, "camera": camera, "color_by": color_by, **picture}
        self.win = ViewerWindow(sim, pic, title=title, save_dir=save_dir, name=name, log=log)
        self.realtime = bool(realtime)
        self.pacer = Pacer(sim.dt, scale)
        self.paused = False
        self._last_wall = time.perf_counter()
        self._last_steps = int(sim.steps)
        self._pace_origin = (self._last_wall, sim.time)
        self.syncs = 0
        self._show()

    def is_running(self) -> bool:
        """False once the window has been closed (ESC, its close button, or :meth:`close`)."""
        return self.win.running

    def _status(self) -> list[str]:
        sim = self.sim
        sps, _ = self.pacer.rates()
        frags, broken = len(sim.fragments()), int(sim.broken_links())
        pace = f"paced to time scale {scale_text(self.pacer.scale)}" if self.realtime else "not paced"
        return [f"t = {sim.time:.4f} s    step {sim.steps}    sync {self.syncs}",
                f"fragments {frags}    broken cement links {broken}",
                f"{'-' if sps is None else f'{sps:,.0f}'} steps/s (the script's)    {pace}",
                "held: SPACE lets the script go on, . one sync" if self.paused else "driven by the script",
                f"{self.win.style}, colour by {self.win.color_by.replace('_', ' ')}",
                self.win.drawing.legend()]

    def _handle(self, keys) -> bool:
        """Act on the keys; True when a held sync may let one through (".")."""
        once = False
        for k in keys:
            if k == "space":
                self.paused = not self.paused
                self.win.say("holding the script" if self.paused else "the script goes on")
            elif k == ".":
                once = True
            elif k == "r":
                self.win.say("R: the script owns the simulation; restart it there")
            elif k == "+":
                self.win.say(f"time scale {scale_text(self.pacer.faster())}" + ("" if self.realtime else
                             " (applies with realtime=True)"))
            elif k == "-":
                self.win.say(f"time scale {scale_text(self.pacer.slower())}" + ("" if self.realtime else
                             " (applies with realtime=True)"))
        return once

    def _show(self) -> None:
        self.win.show(self._status())

    def sync(self) -> bool:
        """Show the simulation as it is now and handle the window's keys and mouse; returns
        :meth:`is_running`. Holds while the viewer is paused (SPACE)."""
        if not self.is_running():
            return False
        now = time.perf_counter()
        steps = int(self.sim.steps)
        self.pacer.record(now, steps - self._last_steps, now - self._last_wall)
        self.syncs += 1
        once = self._handle(self.win.poll())
        if self.realtime and not self.paused:
            w0, s0 = self._pace_origin
            ahead = (self.sim.time - s0) / self.pacer.scale - (now - w0)
            if ahead > 0:
                time.sleep(min(ahead, 1.0))
            elif ahead < -0.25:  # too slow for the scale: do not race to catch up later
                self._pace_origin = (now, self.sim.time)
        self._show()
        while self.paused and not once and self.is_running():
            once = self._handle(self.win.poll())
            self._show()
            self._pace_origin = (time.perf_counter(), self.sim.time)
        self._last_wall, self._last_steps = time.perf_counter(), int(self.sim.steps)
        return self.is_running()

    def screenshot(self, path) -> str:
        """Save what the window shows now (panel included) as a PNG at ``path``; returns the path."""
        img = self.win.show(self._status(), capture=True)
        return str(self.win.save_png(img, path))

    def close(self) -> None:
        """Close the window (a recording in progress is finished)."""
        self.win.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
