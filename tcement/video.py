"""Writing rendered frames: a PNG sequence ``frames/frame_00000.png ...`` and an H.264 MP4.

Every file appears atomically: a PNG is written to a temporary name and renamed; the MP4 is
encoded to ``<name>.mp4.partial`` and renamed when the writer closes, so a crashed or
interrupted run never leaves a file that looks complete. The MP4 is encoded by imageio's
ffmpeg backend, ``imageio-ffmpeg`` (its wheel ships the ffmpeg binary): libx264, yuv420p (plays everywhere),
at the requested frame rate. yuv420p needs even sizes: odd frames are padded by one row or
column (edge pixels repeated).

PNG encoding runs on a background thread (zlib releases the GIL) so it overlaps the next
simulation steps; errors surface at the next :meth:`FrameWriter.add` or at :meth:`close`.
"""

from __future__ import annotations

import os
import queue
import threading
from pathlib import Path

import numpy as np

FRAME_PATTERN = "frame_{:05d}.png"


def _as_frame(frame) -> np.ndarray:
    a = np.asarray(frame)
    if a.ndim == 2:
        a = np.repeat(a[:, :, None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"a frame must be an (H, W, 3) RGB array, got shape {a.shape}")
    if a.shape[2] == 4:
        a = a[:, :, :3]
    if a.dtype != np.uint8:
        if np.issubdtype(a.dtype, np.floating):
            a = np.clip(np.rint(np.asarray(a, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)
        else:
            raise ValueError(f"a frame must be uint8 (0..255) or float (0..1), got dtype {a.dtype}")
    return a


def pad_even(frame: np.ndarray) -> np.ndarray:
    """Pad an (H, W, 3) frame by one edge row / column where H or W is odd (yuv420p needs even)."""
    h, w = frame.shape[:2]
    ph, pw = h % 2, w % 2
    if not (ph or pw):
        return frame
    return np.pad(frame, ((0, ph), (0, pw), (0, 0)), mode="edge")


def write_png(path, frame, compress_level: int = 1) -> Path:
    """Write one frame (H, W, 3) uint8 as a PNG, atomically (temporary name, then rename)."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        iio.imwrite(tmp, np.ascontiguousarray(_as_frame(frame)), extension=".png", compress_level=compress_level)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


class FrameWriter:
    """Collects rendered frames into ``out_dir/frames/frame_00000.png ...`` (``frames``) and
    ``out_dir/<video_name>`` (``video``), an H.264/yuv420p MP4 at ``fps`` frames per second.

    ``add(frame)`` takes an (H, W, 3) uint8 array (float in [0, 1] is converted); all frames
    must have the size of the first. ``close()`` finishes the files (also on ``with`` exit; on an
    exception inside the ``with`` block the partial MP4 is removed). ``crf``: x264 quality
    (lower is better, 18 is visually lossless). ``png_compression``: zlib level 0..9.
    ``frame_dir``: where the PNGs go (default ``out_dir/frames``). ``start``: continue a stopped
    run at this frame index; frames ``0 .. start-1`` must already be PNGs in ``frame_dir`` and are
    fed to the new MP4 first (``flush()`` before a checkpoint makes sure they are on disk).
    """

    def __init__(self, out_dir, fps: float = 25, video_name: str = "name.mp4", frames: bool = True,
                 video: bool = True, crf: int = 18, png_compression: int = 1, background: bool = True,
                 frame_dir=None, start: int = 0):
        try:
            fps = float(fps)
        except (TypeError, ValueError):
            raise ValueError(f"fps must be a number of frames per second, got {fps!r}") from None
        if not np.isfinite(fps) or fps <= 0 or fps > 1000:
            raise ValueError(f"fps must be in (0, 1000] frames per second, got {fps!r}")
        if not isinstance(video_name, str) or not video_name or "/" in video_name or os.sep in video_name:
            raise ValueError(f"video_name must be a plain file name such as 'run.mp4', got {video_name!r}")
        if not video_name.lower().endswith(".mp4"):
            video_name += ".mp4"
        if not (0 <= int(png_compression) <= 9):
            raise ValueError(f"png_compression must be a zlib level 0..9, got {png_compression!r}")
        self.out_dir = Path(out_dir).absolute()
        self.fps = fps
        self.frames = bool(frames)
        self.video = bool(video)
        self.crf = int(crf)
        self.png_compression = int(png_compression)
        self.frame_dir = self.out_dir / "frames" if frame_dir is None else Path(frame_dir).absolute()
        self.video_path = self.out_dir / video_name
        self.partial_path = self.out_dir / (video_name + ".partial")
        self.count = 0
        self.size: tuple[int, int] | None = None  # (width, height) of the frames as given
        self._writer = None
        self._closed = False
        self._error: BaseException | None = None
        self._queue: queue.Queue | None = None
        self._thread: threading.Thread | None = None
        self.out_dir.mkdir(parents=True, exist_ok=True)
        start = int(start)
        if start < 0:
            raise ValueError(f"start must be a frame index >= 0, got {start}")
        if start and not self.frames:
            raise ValueError("resuming at a frame needs the PNG frames (frames=True): the video is "
                             "encoded again from them")
        if self.frames:
            self.frame_dir.mkdir(parents=True, exist_ok=True)
            if start:
                self._replay(start)
            if background:
                self._queue = queue.Queue(maxsize=8)
                self._thread = threading.Thread(target=self._png_worker, name="tcement-png", daemon=True)
                self._thread.start()

    def _replay(self, start: int) -> None:
        """Continue a stopped run at frame ``start``: frames 0..start-1 are already PNGs in
        ``frame_dir``; they are checked and fed to a new video encoder (PNG is lossless, so the
        MP4 gets exactly the pixels an uninterrupted run gave it)."""
        import imageio.v3 as iio

        for idx in range(start):
            path = self.frame_dir / FRAME_PATTERN.format(idx)
            if not path.is_file():
                raise FileNotFoundError(f"{path}: frame {idx} is missing, so the run cannot be resumed at frame "
                                        f"{start} (its frames were removed)")
            f = _as_frame(iio.imread(path))
            self._check_size(f, str(path))
            if self.video:
                self._writer.send(np.ascontiguousarray(pad_even(f)))
        self.count = start

    def _check_size(self, f: np.ndarray, what: str) -> None:
        """The first frame fixes the size (and starts the encoder); later ones must match it."""
        h, w = f.shape[:2]
        if self.size is None:
            self.size = (w, h)
            if self.video:
                self._open_video(w, h)
        elif self.size != (w, h):
            raise ValueError(f"{what} is {w}x{h}, the first frame was {self.size[0]}x{self.size[1]}")

    def flush(self) -> None:
        """Wait until every PNG given so far is on disk (raises a pending write error)."""
        if self._queue is not None:
            self._queue.join()
        self._raise_pending()

    # ------------------------------------------------------------------ PNG thread
    def _png_worker(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is None:
                    return
                if self._error is None:
                    path, frame = item
                    write_png(path, frame, self.png_compression)
            except BaseException as e:  # reported by add()/close()
                self._error = e
            finally:
                self._queue.task_done()

    def _raise_pending(self) -> None:
        if self._error is not None:
            err, self._error = self._error, None
            raise RuntimeError(f"writing a PNG frame failed: {err}") from err

    # ------------------------------------------------------------------ video
    def _open_video(self, w: int, h: int) -> None:
        # imageio's FFMPEG format picks the container from the file extension and refuses
        # ".partial"; its backend, imageio-ffmpeg, takes the container explicitly (-f mp4).
        import imageio_ffmpeg

        if self.partial_path.exists():
            self.partial_path.unlink()
        gen = imageio_ffmpeg.write_frames(
            str(self.partial_path), (w + w % 2, h + h % 2), pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
            fps=self.fps, codec="libx264", quality=None, macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-crf", str(self.crf), "-preset", "veryfast", "-movflags", "+faststart",
                           "-f", "mp4"],
        )
        gen.send(None)  # starts ffmpeg
        self._writer = gen

    # ------------------------------------------------------------------ API
    def add(self, frame) -> int:
        """Write one frame; returns its index."""
        if self._closed:
            raise RuntimeError("this FrameWriter is closed")
        self._raise_pending()
        f = _as_frame(frame)
        self._check_size(f, f"frame {self.count}")
        idx = self.count
        if self.frames:
            path = self.frame_dir / FRAME_PATTERN.format(idx)
            if self._queue is not None:
                self._queue.put((path, np.array(f, copy=True)))
            else:
                write_png(path, f, self.png_compression)
        if self.video:
            self._writer.send(np.ascontiguousarray(pad_even(f)))
        self.count += 1
        return idx

    def close(self, discard: bool = False) -> None:
        """Finish: wait for the PNGs, finalize the MP4 and rename it into place (or remove it,
        with ``discard`` or when no frame was added)."""
        if self._closed:
            return
        self._closed = True
        err = None
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        if self._writer is not None:
            try:
                self._writer.close()
            except BaseException as e:  # ffmpeg failed
                err = e
            self._writer = None
            if err is None and not discard and self.count and (
                    not self.partial_path.exists() or self.partial_path.stat().st_size == 0):
                err = RuntimeError("ffmpeg wrote no data")
            if discard or err is not None or self.count == 0:
                if self.partial_path.exists():
                    self.partial_path.unlink()
            else:
                os.replace(self.partial_path, self.video_path)
        if err is not None:
            raise RuntimeError(f"encoding {self.video_path} failed: {err}") from err
        self._raise_pending()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(discard=exc_type is not None)
        return False

    def __del__(self):  # a writer dropped without close(): do not leave a thread behind
        try:
            if not self._closed and self._thread is not None:
                self._queue.put(None)
        except Exception:
            pass


def read_video_info(path) -> dict:
    """Frame count, size and frame rate of a video: dict(frames, width, height, fps, duration,
    codec). Counts frames by decoding (exact)."""
    import imageio_ffmpeg

    path = str(path)
    if not os.path.exists(path):
        raise FileNotFoundError(path)
    gen = imageio_ffmpeg.read_frames(path)
    try:
        meta = next(gen)
    finally:
        gen.close()
    nframes, secs = imageio_ffmpeg.count_frames_and_secs(path)
    w, h = meta["size"]
    return {"frames": int(nframes), "width": int(w), "height": int(h), "fps": float(meta["fps"]),
            "duration": float(secs), "codec": meta.get("codec", ""), "pix_fmt": meta.get("pix_fmt", "")}
