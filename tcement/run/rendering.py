"""The optional rendering block of a run: a Renderer and a FrameWriter, or nothing (with one line
saying why); the camera of every frame (:func:`run_framing`) and the output options the loop reads
(:func:`playback_fps`, :func:`color_by`)."""

from __future__ import annotations

import time
from pathlib import Path


def picture_of(cfg) -> dict:
    """The pictures a run of ``cfg`` draws, as :class:`tcement.render.Renderer` arguments: width,
    height (pixels), style, camera (the parts ``output.camera`` gives; the automatic camera's rule
    fills in the rest), color_by (:func:`color_by`)."""
    o = cfg.output
    return {"width": int(o.resolution[0]), "height": int(o.resolution[1]), "style": o.style,
            "camera": camera_spec(o), "color_by": color_by(o)}


def playback_fps(o) -> float:
    """Frames per second of the video: ``output.playback_fps``, by default ``output.fps``."""
    return float(o.playback_fps if getattr(o, "playback_fps", None) is not None else o.fps)


def color_by(o) -> str:
    """``output.color_by``; by default fragment colours in the solid style, atom colours in lines."""
    c = getattr(o, "color_by", None)
    return c if c is not None else ("fragment" if o.style == "solid" else "atom")


def camera_spec(o) -> dict:
    """``output.camera`` as a dict of the parts given (the rest: the automatic camera's)."""
    cam = o.camera.model_dump() if hasattr(o.camera, "model_dump") else dict(o.camera)
    return {k: v for k, v in cam.items() if v is not None}


def run_framing(sim, cfg):
    """The camera rule of a run of ``cfg`` (:class:`tcement.render.framing.Framing`): a fixed
    ``output.camera.position`` wins; otherwise every visible mass of every frame is kept in view."""
    from ..render.framing import scene_framing

    o = cfg.output
    return scene_framing(sim, int(o.resolution[0]), int(o.resolution[1]), camera_spec(o), playback_fps(o),
                         fps=o.fps)


class _Render:
    """The optional rendering block: a Renderer + FrameWriter, or nothing (with one line saying why)."""

    def __init__(self, sim, cfg, out: Path, frames: bool, video: bool, log, frame_dir=None, start: int = 0):
        self.renderer = self.writer = None
        self.log = log
        self.frame_s = 0.0
        self.count = 0
        self.replayed = 0  # frames written before a resume, fed to the video again
        self._camera = None  # the camera of the next picture, when it is not the drawing's yet
        o = cfg.output
        try:
            from ..render import Renderer, rendering_available
        except ImportError as e:
            log(f"rendering skipped: tcement.render is not installed ({e}); metrics are still written")
            return
        ok, msg = rendering_available()
        if not ok:
            log(f"rendering skipped: {msg}")
            return
        try:
            self.renderer = Renderer(sim, **picture_of(cfg), movable_camera=True)
        except Exception as e:  # the renderer must never stop a run
            log(f"rendering skipped: {type(e).__name__}: {e}")
            self.renderer = None
            return
        if frames or video:
            try:
                from ..video import FrameWriter

                self.writer = FrameWriter(out, fps=playback_fps(o), video_name=f"{cfg.name}.mp4", frames=frames, video=video,
                                          frame_dir=frame_dir, start=start)
                self.replayed = int(start)
            except FileNotFoundError:  # resuming without the frames written before
                self.close(discard=True)
                raise
            except Exception as e:
                log(f"video/frames skipped: {type(e).__name__}: {e}")
                self.writer = None

    @property
    def active(self) -> bool:
        return self.renderer is not None

    def image(self, sim):
        t0 = time.perf_counter()
        if self.renderer is None or not self._set_camera():
            return None
        try:
            img = self.renderer.render(sim)
        except Exception as e:
            self.log(f"rendering stopped: {type(e).__name__}: {e}")
            self.close(discard=True)
            return None
        self.frame_s += time.perf_counter() - t0
        self.count += 1
        return img

    def _set_camera(self) -> bool:
        """Give the drawing the camera of the frame to draw, if it changed since the last picture.
        False when that stopped the rendering."""
        camera, self._camera = self._camera, None
        if camera is None:
            return True
        try:
            self.renderer.drawing.set_camera(camera)
        except Exception as e:
            self.log(f"rendering stopped: {type(e).__name__}: {e}")
            self.close(discard=True)
            return False
        return True

    def add(self, sim, camera=None) -> None:
        """Draw and write the next frame, seen by ``camera`` (default: the renderer's). Without
        frames or a video to write, only the camera is kept, for the still drawn after the last
        frame: the drawing's ground follows a camera only when a picture is drawn (a few ms a
        frame on the 2-core machine)."""
        if self.renderer is not None and camera is not None:
            self._camera = camera
        if self.writer is None:
            return
        img = self.image(sim)
        if img is None or self.writer is None:
            return
        try:
            self.writer.add(img)
        except Exception as e:
            self.log(f"frame writing stopped: {type(e).__name__}: {e}")
            self.close(discard=True)

    def flush(self) -> None:
        """Every frame given so far is on disk (before a checkpoint names it)."""
        if self.writer is not None:
            try:
                self.writer.flush()
            except Exception as e:
                self.log(f"frame writing stopped: {type(e).__name__}: {e}")
                self.close(discard=True)

    def close(self, discard: bool = False) -> None:
        if self.writer is not None:
            try:
                self.writer.close(discard=discard) if discard else self.writer.close()
            except Exception as e:
                self.log(f"video writer: {type(e).__name__}: {e}")
            self.writer = None
        if self.renderer is not None:
            try:
                self.renderer.close()
            except Exception:
                pass
            self.renderer = None

