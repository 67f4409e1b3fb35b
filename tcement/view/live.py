"""The live viewer: steps a simulation in real time (or slow motion) and shows it, until the
window closes. Used by ``tcement view`` and ``Simulation.view()``.

Keys (besides the window's L, O, C, F, S, V, H, ESC): SPACE pauses and resumes, ``.`` steps to the
next frame of the run (the moments ``tcement run`` draws: whole numbers of ``steps_per_frame``
steps after the start) and pauses, R goes back to the start (the state saved when the viewer
opened), ``+`` and ``-`` change the time scale. At the end of the run (``end_frame``) it pauses;
SPACE goes on past it.
"""

from __future__ import annotations

import time

from ..blowup import SimulationBlowUp
from ..run.schedule import frames_until, steps_per_frame
from .pacing import Pacer, scale_text
from .window import ViewerWindow

#: Wall time (s) of stepping per displayed frame while running to ``until`` as fast as possible.
FAST_BUDGET = 0.1


class LiveView:
    """A live view of ``sim``: see the module docstring. ``picture``, ``title``, ``save_dir``,
    ``name``, ``log``: :class:`ViewerWindow`'s. ``steps_per_frame``: steps between two frames of
    the run; ``end_frame``: the run's last frame (None: no end); ``scale``: the time scale at the
    start (simulated seconds per wall second); ``framing``: a function making the run's camera rule
    (:class:`tcement.render.framing.Framing`) for the window, which then takes the run's camera at
    every frame of the run (as the run's pictures do) until the mouse moves the camera; R starts it
    again (None: the drawing's camera, moved only by the mouse)."""

    def __init__(self, sim, picture: dict, *, steps_per_frame: int, end_frame: int | None = None, scale: float = 1.0,
                 title: str = "tcement view", save_dir=None, name: str = "view", log=None, framing=None):
        self.sim = sim
        self.spf = int(steps_per_frame)
        if self.spf < 1:
            raise ValueError(f"steps_per_frame must be >= 1, got {steps_per_frame!r}")
        self.end_frame = end_frame
        self.step0 = int(sim.steps)
        self.start_state = sim.get_state()
        self.pacer = Pacer(sim.dt, scale)
        self.win = ViewerWindow(sim, picture, title=title, save_dir=save_dir, name=name, log=log)
        self.win.where = lambda: f"t = {self.t:.4f} s, step {self.steps_since_start}"
        self.paused = False
        self.past_end = False  # SPACE at the end goes on past it
        self.state_text = "running"
        self._counts = (None, 0, 0)  # (steps, fragments, broken links) last measured
        self._make_framing = framing
        self._follow()

    # ------------------------------------------------------------------ where it is
    @property
    def steps_since_start(self) -> int:
        return int(self.sim.steps) - self.step0

    @property
    def t(self) -> float:
        """Simulated time since the start (the release of a config's scene), s."""
        return self.steps_since_start * self.sim.dt

    def _measures(self) -> tuple[int, int]:
        if self._counts[0] != self.sim.steps:
            self._counts = (self.sim.steps, len(self.sim.fragments()), int(self.sim.broken_links()))
        return self._counts[1], self._counts[2]

    def status(self) -> list[str]:
        """The panel's lines."""
        k = self.steps_since_start
        frags, broken = self._measures()
        sps, rtf = self.pacer.rates()
        scale = self.pacer.scale
        frame = f"frame {k // self.spf}" if k % self.spf == 0 else f"{k % self.spf} steps after frame {k // self.spf}"
        lines = [f"t = {self.t:.4f} s    step {k} ({frame})",
                 f"fragments {frags}    broken cement links {broken}",
                 f"{'-' if sps is None else f'{sps:,.0f}'} steps/s    real-time factor "
                 f"{'-' if rtf is None or self.paused or self.state_text == 'at --until' else f'{rtf:.3g}'}"]
        speed = f"time scale {scale_text(scale)}"
        if not self.paused and rtf is not None and self.pacer.behind:
            speed += f" (too fast for this machine: {rtf:.2g})"
        elif not self.paused and rtf is not None and scale == 1 and abs(rtf - 1) < 0.1:
            speed += " (real time)"
        lines.append(f"{speed}    {self.state_text}")
        lines.append(f"{self.win.style}, colour by {self.win.color_by.replace('_', ' ')}")
        lines.append(self.win.drawing.legend())
        return lines

    # ------------------------------------------------------------------ actions
    def pause(self, paused: bool) -> None:
        self.paused = paused
        self.pacer.reset()
        self.state_text = "paused" if paused else "running"
        self.win.say(f"{'paused' if paused else 'running'} at t = {self.t:.4f} s (step {self.steps_since_start})")

    def restart(self) -> None:
        self.sim.set_state(self.start_state)
        self._follow()
        self.past_end = False
        self.pacer.reset()
        self._counts = (None, 0, 0)
        self.win.say("restarted from the start")

    def one_frame(self) -> None:
        """Step to the next frame of the run, then pause."""
        k = self.steps_since_start
        self._step((k // self.spf + 1) * self.spf - k)
        self.paused = True
        self.state_text = "paused"
        self.pacer.reset()
        self.win.say(f"one frame: t = {self.t:.4f} s (step {self.steps_since_start}, frame "
                     f"{self.steps_since_start // self.spf})")

    def handle(self, key: str) -> None:
        if key == "space":
            if self.paused and self._at_end():
                self.past_end = True
            self.pause(not self.paused)
        elif key == ".":
            self.one_frame()
        elif key == "r":
            self.restart()
        elif key == "+":
            self.win.say(f"time scale {scale_text(self.pacer.faster())}")
        elif key == "-":
            self.win.say(f"time scale {scale_text(self.pacer.slower())}")

    # ------------------------------------------------------------------ the run's camera
    def _follow(self) -> None:
        """Follow the run's camera rule from this frame on (a new rule, as at a run's start)."""
        self.framing = self._make_framing() if self._make_framing is not None else None
        self._camera_set = None
        self._at_frame()

    def _at_frame(self) -> None:
        """At a frame of the run: the rule's camera for it, unless the mouse has moved the camera."""
        if self.framing is None:
            return
        if self._camera_set is not None and self.win.camera is not self._camera_set:
            self.framing = None  # the user's camera from now on
            return
        cam = self.framing.update(self.sim.positions(), self.sim.velocities())
        self.win.set_camera(cam)
        self._camera_set = cam

    # ------------------------------------------------------------------ stepping
    def _end_step(self):
        return None if self.end_frame is None or self.past_end else self.end_frame * self.spf

    def _at_end(self) -> bool:
        end = self._end_step()
        return end is not None and self.steps_since_start >= end

    def _step(self, n: int) -> float:
        """Take ``n`` steps; the seconds it took. A blow-up pauses the view and says why."""
        if n <= 0:
            return 0.0
        t0 = time.perf_counter()
        try:
            while n > 0:  # to each frame of the run in turn: the camera rule sees every frame
                k = self.steps_since_start
                m = min(n, self.spf - k % self.spf)
                self.sim.step(m)
                n -= m
                if (k + m) % self.spf == 0:
                    self._at_frame()
        except SimulationBlowUp as e:
            self.paused = True
            self.state_text = "stopped"
            self.win.say(f"{e} (R restarts)")
        return time.perf_counter() - t0

    def run(self, until_frame: int | None = None, screenshot=None) -> int:
        """Show the simulation until the window closes (returns 0), or with ``until_frame`` step as
        fast as possible to that frame of the run and pause there; with ``screenshot`` (a path),
        save what the window shows at that frame and close (returns 0; 1 after a blow-up)."""
        win = self.win
        target = None if until_frame is None else int(until_frame) * self.spf
        if target is not None:
            self.state_text = f"stepping to t = {target * self.sim.dt:.4f} s"
        at_target = 0
        last = time.perf_counter()
        try:
            while win.running:
                for key in win.poll():
                    if target is None:
                        self.handle(key)
                now = time.perf_counter()
                gap, last = now - last, now
                taken = busy = 0
                if target is not None:
                    remaining = target - self.steps_since_start
                    sps, _ = self.pacer.rates()
                    n = remaining if sps is None else min(remaining, max(self.spf, int(sps * FAST_BUDGET)))
                    busy, taken = self._step(n), n
                    if self.state_text == "stopped":
                        return 1
                elif not self.paused:
                    n = self.pacer.steps_for(gap)
                    end = self._end_step()
                    if end is not None:
                        n = min(n, max(end - self.steps_since_start, 0))
                    busy, taken = self._step(n), n
                    if self._at_end():
                        self.paused = True
                        self.state_text = "end of the run: R restarts, SPACE goes on"
                        self.win.say(f"end of the run at t = {self.t:.4f} s")
                self.pacer.record(time.perf_counter(), taken, busy)
                capture = False
                if target is not None and self.steps_since_start >= target:
                    at_target += 1
                    self.state_text = "at --until"
                    # ImGui lays a panel out in its first frame and draws it from the next: capture the second
                    capture = screenshot is not None and at_target >= 2
                img = win.show(self.status(), capture=capture)
                if capture:
                    win.save_png(img, screenshot)
                    return 0
                if target is not None and self.steps_since_start >= target and screenshot is None:
                    target = None
                    self.pause(True)
            return 0
        finally:
            win.close()


def view(sim, *, width: int = 1280, height: int = 720, style: str = "lines", camera=None, color_by: str = "atom",
         fps: float = 25.0, duration: float | None = None, until: float | None = None, screenshot=None,
         scale: float = 1.0, title: str = "tcement view", save_dir=None, name: str = "view", log=None, **picture) -> int:
    """Show ``sim`` live in a window until it is closed (blocking); time runs from ``sim``'s
    current state, which R goes back to. fps: the frames ``.`` steps to (``fps`` per simulated
    second); duration (s): pause there (None: no end); until (s): step there as fast as possible
    and pause, or with ``screenshot`` (a PNG path) save what the window shows and close. The
    picture options are :class:`tcement.render.Renderer`'s. Returns 0 (1 after a blow-up while
    running to ``until``)."""
    check_times(duration, until, screenshot)
    spf = steps_per_frame(fps, sim.dt)
    frame_dt = spf * sim.dt
    end = None if duration is None else frames_until(duration, frame_dt)
    pic = {"width": width, "height": height, "style": style, "camera": camera, "color_by": color_by, **picture}
    from ..render.framing import scene_framing

    def framing():
        return scene_framing(sim, width, height, camera, fps, fps=fps)

    live = LiveView(sim, pic, steps_per_frame=spf, end_frame=end, scale=scale, title=title, save_dir=save_dir,
                    name=name, log=log, framing=framing)
    return live.run(until_frame=None if until is None else frames_until(until, frame_dt), screenshot=screenshot)


def check_times(duration, until, screenshot) -> None:
    import math

    for nm, v in (("duration", duration), ("until", until)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0):
            raise ValueError(f"{nm} must be a time >= 0 s, got {v!r}")
    if screenshot is not None and until is None:
        raise ValueError("a screenshot is taken at --until T: give until")
    if until is not None and duration is not None and until > duration + 1e-12:
        raise ValueError(f"until {until:g} s is after the end of the run ({duration:g} s)")
