"""The viewer's window: a visible GGUI window showing a scene with the run's drawing
(:class:`tcement.render.SceneDrawing`), a panel, the mouse camera, keys, screenshots and recording.

What is drawn is the offscreen renderer's frame (same drawing, same camera rule, same size), so a
screenshot matches the run's picture of the same moment everywhere but under the panel. The window
does not step the simulation: :mod:`.live` and :mod:`.passive` do, and read the key actions from
:meth:`ViewerWindow.poll`.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..render import COLOR_MODES, STYLES, SceneDrawing, rendering_available, to_uint8
from ..render.window import SharedWindow
from .display import NoDisplay, check_display
from .orbit import frame_points, orbit, pan, zoom
from .xkeys import XKeys

#: GGUI's key names -> the viewer's actions' keys
GGUI_KEYS = {" ": "space", "Escape": "escape", "Right": ".", "Up": "+", "Down": "-",
             **{c: c for c in "rlocsvhf"}}
#: The keys, as the panel's help lists them.
HELP = ("SPACE pause/resume   .  one frame   R restart",
        "+ / -  time scale (also Up / Down; Right = .)",
        "L / O  lines / solid   C colours   F frame all",
        "S  save a PNG   V  record an MP4 (V again: stop)",
        "drag: left orbit, right or Shift pan,",
        "      middle or Ctrl zoom    H help   ESC quit")
#: Panel size in pixels (ImGui's default font is 13 px: about 7 px a character, 17 a line).
PANEL_WIDTH = 390
PANEL_LINE = 17
PANEL_MARGIN = 8
#: Frames per second of the MP4 of what is shown (frames repeat where the display is slower).
RECORD_FPS = 30


def panel_height(lines: int) -> int:
    """Pixels of a panel of ``lines`` text lines (title bar and margins included)."""
    return 19 + 2 * PANEL_MARGIN + PANEL_LINE * int(lines)


def next_free(directory: Path, stem: str, suffix: str) -> Path:
    """``directory/stem_001suffix``, or the first number not taken (nothing is overwritten)."""
    directory.mkdir(parents=True, exist_ok=True)
    k = 1
    while True:
        p = directory / f"{stem}_{k:03d}{suffix}"
        if not p.exists() and not (directory / f"{p.name}.partial").exists():
            return p
        k += 1


def _log(msg: str) -> None:
    print(f"tcement view: {msg}", file=sys.stderr, flush=True)


class ViewerWindow:
    """A visible window drawing ``sim``.

    picture: the run's picture options (``width``, ``height``, ``style``, ``camera``, and any other
    :class:`SceneDrawing` option such as ``color_by``); title: the window's; save_dir: where S and V
    write (made when first used); name: the stem of those files; log: one-line messages (default:
    stderr)."""

    def __init__(self, sim, picture: dict, title: str = "tcement view", save_dir=None, name: str = "view", log=None):
        check_display()
        ok, msg = rendering_available()
        if not ok:
            raise NoDisplay(msg)
        opts = dict(picture)
        self.width, self.height = int(opts.pop("width")), int(opts.pop("height"))
        self.style = opts.pop("style", "lines")
        camera = opts.pop("camera", None)
        self.color_by = opts.pop("color_by", "atom")
        if self.style not in STYLES:
            raise ValueError(f"style must be one of {STYLES}, got {self.style!r}")
        self._opts = opts
        self.sim = sim
        self.log = log or _log
        self.save_dir = Path(save_dir) if save_dir is not None else Path("renders") / "view"
        self.name = name
        self.title = title
        self.x_start = np.asarray(sim.positions(), dtype=np.float64)
        self._drawings: dict = {}
        first = self._drawing(self.style, camera)  # before the window: option errors open nothing
        self.home = first.camera
        self.camera = first.camera
        try:
            self.window, self.canvas, self.scene = SharedWindow.open_visible(
                title, (self.width, self.height), owner="a tcement viewer window")
        except Exception:
            self._close_drawings()
            raise
        self.gui = self.window.get_gui()
        self.keys = XKeys(title)
        self.show_help = False
        self.message = ""
        self._drag = None  # (button kind, last cursor) while a drag goes on
        self._recorder = None
        self._rec_next = 0.0
        self._rec_path = None
        self.closed = False
        self.frames_shown = 0
        #: says where the simulation is, for the messages of S and V (set by the live and passive viewers)
        self.where = lambda: f"t = {sim.time:.4f} s, step {sim.steps}"

    # ------------------------------------------------------------------ drawings
    def _drawing(self, style: str, camera=None) -> SceneDrawing:
        d = self._drawings.get(style)
        if d is None:
            cam = camera if camera is not None else getattr(self, "camera", None)
            d = SceneDrawing(self.sim, self.width, self.height, style, cam, positions=self.x_start,
                             movable_camera=True, color_by=self.color_by, **self._opts)
            self._drawings[style] = d
        elif d.camera is not self.camera and getattr(self, "camera", None) is not None:
            d.set_camera(self.camera)
        d.color_by = self.color_by
        return d

    @property
    def drawing(self) -> SceneDrawing:
        return self._drawing(self.style)

    def set_style(self, style: str) -> None:
        self.style = style
        self.say(f"style {style}")

    def next_color(self) -> str:
        k = COLOR_MODES.index(self.color_by)
        self.color_by = COLOR_MODES[(k + 1) % len(COLOR_MODES)]
        self.drawing.color_by = self.color_by
        self.say(f"colour by {self.color_by.replace('_', ' ')}")
        return self.color_by

    def set_camera(self, camera) -> None:
        self.camera = camera
        self.drawing.set_camera(camera)

    def frame_objects(self) -> None:
        """F: frame the visible masses where they are now, from the current direction."""
        d = self.drawing
        pts = d.visible_positions(self.sim)
        self.set_camera(frame_points(self.camera, pts, self.width / self.height, pad=float(d.radius.max())))
        self.say("framed the objects")

    # ------------------------------------------------------------------ input
    @property
    def running(self) -> bool:
        return not self.closed and bool(self.window.running)

    def say(self, msg: str) -> None:
        """A message on the panel and on the log."""
        self.message = msg
        self.log(msg)

    def poll(self) -> list[str]:
        """Keys pressed since the last call (the viewer's names: "space", ".", "+", "-", "r", ...,
        "escape"); handles the mouse camera on the way. Keys the window handles itself (L, O, C, F,
        S, V, H, ESC) are returned too, after being handled."""
        if self.closed:
            return []
        import taichi as ti

        keys = []
        for e in self.window.get_events(ti.ui.PRESS):
            k = GGUI_KEYS.get(e.key)
            if k is not None:
                keys.append(k)
        keys += self.keys.poll()
        for k in keys:
            if k == "l":
                self.set_style("lines")
            elif k == "o":
                self.set_style("solid")
            elif k == "c":
                self.next_color()
            elif k == "f":
                self.frame_objects()
            elif k == "h":
                self.show_help = not self.show_help
                self.log(f"help {'shown' if self.show_help else 'hidden'}")
            elif k == "s":
                self._want_shot = True
            elif k == "v":
                self.toggle_recording()
            elif k == "escape":
                self.window.running = False
        self._mouse()
        return keys

    def _over_panel(self, x: float, y: float, lines: int) -> bool:
        px, py = x * self.width, (1.0 - y) * self.height
        return px < PANEL_WIDTH + PANEL_MARGIN and py < panel_height(lines) + PANEL_MARGIN

    def _mouse(self) -> None:
        import taichi as ti

        w = self.window
        x, y = w.get_cursor_pos()
        lmb, rmb, mmb = w.is_pressed(ti.ui.LMB), w.is_pressed(ti.ui.RMB), w.is_pressed(ti.ui.MMB)
        shift, ctrl = w.is_pressed(ti.ui.SHIFT), w.is_pressed(ti.ui.CTRL)
        kind = None
        if mmb or (lmb and ctrl):
            kind = "zoom"
        elif rmb or (lmb and shift):
            kind = "pan"
        elif lmb:
            kind = "orbit"
        if kind is None:
            self._drag = None
            return
        if self._drag is None:
            if self._over_panel(x, y, getattr(self, "_panel_lines", 8)):
                self._drag = ("panel", (x, y))
            else:
                self._drag = (kind, (x, y))
            return
        was, (x0, y0) = self._drag
        self._drag = (was if was == "panel" else kind, (x, y))
        dx, dy = x - x0, y - y0
        if was == "panel" or (dx == 0 and dy == 0):
            return
        if kind == "orbit":
            self.set_camera(orbit(self.camera, dx, dy))
        elif kind == "pan":
            self.set_camera(pan(self.camera, dx, dy, self.width / self.height))
        else:
            self.set_camera(zoom(self.camera, dy))

    # ------------------------------------------------------------------ frames
    _want_shot = False

    def show(self, status: list[str], capture: bool = False):
        """Draw ``sim`` now with the panel's ``status`` lines; returns the picture shown ((H, W, 3)
        uint8, panel included) when ``capture`` or when S or V needs it, else None."""
        if self.closed:
            return None
        d = self.drawing
        d.update(self.sim)
        d.draw(self.canvas, self.scene)
        lines = list(status)
        if self.message:
            lines.append(self.message)
        lines += list(HELP) if self.show_help else ["H  keys and mouse"]
        self._panel_lines = len(lines)
        with self.gui.sub_window("tcement", PANEL_MARGIN / self.width, PANEL_MARGIN / self.height,
                                 PANEL_WIDTH / self.width, panel_height(len(lines)) / self.height) as g:
            for ln in lines:
                g.text(ln)
        img = None
        now = time.perf_counter()
        want_rec = self._recorder is not None and now >= self._rec_next
        if capture or self._want_shot or want_rec:
            img = to_uint8(self.window.get_image_buffer_as_numpy())  # the one read-back of this frame
        if self._want_shot:
            self._want_shot = False
            self.save_png(img)
        if want_rec:
            self._record(img, now)
        self.window.show()
        self.frames_shown += 1
        return img

    def save_png(self, img, path=None) -> Path:
        from ..video import write_png

        p = Path(path) if path is not None else next_free(self.save_dir, self.name, ".png")
        write_png(p, img)
        self.say(f"saved {p} ({self.where()})")
        return p

    # ------------------------------------------------------------------ recording
    def toggle_recording(self) -> None:
        if self._recorder is None:
            from ..video import FrameWriter

            p = next_free(self.save_dir, self.name, ".mp4")
            self._recorder = FrameWriter(p.parent, fps=RECORD_FPS, video_name=p.name, frames=False, video=True)
            self._rec_path = p
            self._rec_next = time.perf_counter()
            self.say(f"recording {p}")
        else:
            self._stop_recording()

    def _record(self, img, now: float) -> None:
        n = 0
        while now >= self._rec_next and n < RECORD_FPS:  # repeat a frame where the display was slower
            self._recorder.add(img)
            self._rec_next += 1.0 / RECORD_FPS
            n += 1
        if now >= self._rec_next:  # a long stall: do not fill it
            self._rec_next = now + 1.0 / RECORD_FPS

    def _stop_recording(self) -> None:
        if self._recorder is None:
            return
        rec, self._recorder = self._recorder, None
        count = rec.count
        rec.close()
        self.say(f"recorded {self._rec_path} ({count} frames, {count / RECORD_FPS:.1f} s)")

    # ------------------------------------------------------------------ closing
    def _close_drawings(self) -> None:
        for d in self._drawings.values():
            try:
                d.close()
            except Exception:
                pass
        self._drawings = {}

    def close(self) -> None:
        """Finish a recording, close the window and free the drawings."""
        if self.closed:
            return
        self.closed = True
        try:
            self._stop_recording()
        finally:
            self.keys.close()
            self._close_drawings()
            SharedWindow.close_visible(self.window)

    def __del__(self):
        if not getattr(self, "closed", True):
            try:
                self.close()
            except Exception:
                pass
