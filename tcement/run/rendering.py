"""The optional rendering block of a run: a Renderer and a FrameWriter, or nothing (with one line
saying why)."""

from __future__ import annotations

import time
from pathlib import Path


def picture_of(cfg) -> dict:
    """The pictures a run of ``cfg`` draws, as :class:`tcement.render.Renderer` arguments: width,
    height (pixels), style, camera (the parts ``output.camera`` gives; the automatic camera's rule
    fills in the rest)."""
    o = cfg.output
    cam = {k: v for k, v in o.camera.model_dump().items() if v is not None}
    return {"width": int(o.resolution[0]), "height": int(o.resolution[1]), "style": o.style, "camera": cam}


class _Render:
    """The optional rendering block: a Renderer + FrameWriter, or nothing (with one line saying why)."""

    def __init__(self, sim, cfg, out: Path, frames: bool, video: bool, log, frame_dir=None, start: int = 0):
        self.renderer = self.writer = None
        self.log = log
        self.frame_s = 0.0
        self.count = 0
        self.replayed = 0  # frames written before a resume, fed to the video again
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
            self.renderer = Renderer(sim, **picture_of(cfg))
        except Exception as e:  # the renderer must never stop a run
            log(f"rendering skipped: {type(e).__name__}: {e}")
            self.renderer = None
            return
        if frames or video:
            try:
                from ..video import FrameWriter

                self.writer = FrameWriter(out, fps=o.fps, video_name=f"{cfg.name}.mp4", frames=frames, video=video,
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
        if self.renderer is None:
            return None
        t0 = time.perf_counter()
        try:
            img = self.renderer.render(sim)
        except Exception as e:
            self.log(f"rendering stopped: {type(e).__name__}: {e}")
            self.close(discard=True)
            return None
        self.frame_s += time.perf_counter() - t0
        self.count += 1
        return img

    def add(self, sim) -> None:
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

