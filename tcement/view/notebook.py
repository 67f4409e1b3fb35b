"""``tc.show``: a run's video, a picture, or a simulation's current frame, inline in Jupyter.

Shown through IPython's rich display (``IPython.display``): an MP4 as an HTML5 video (embedded in
the notebook by default, so the saved notebook still plays it), a PNG as an image, a simulation
as a PNG of its current frame rendered offscreen by :class:`tcement.render.Renderer`.
"""

from __future__ import annotations

from pathlib import Path

#: Size of a simulation's frame shown by :func:`show` when none is given (pixels).
DEFAULT_SIZE = (640, 360)
PICTURES = (".png", ".jpg", ".jpeg", ".gif")


def _display():
    try:
        from IPython.display import Image, Video, display
    except ImportError:
        raise ImportError("tc.show shows pictures in Jupyter and needs IPython (pip install ipython); "
                          "in a script, open the files instead") from None
    return Image, Video, display


def _run_video(folder: Path):
    """A run folder's MP4 (``<name>.mp4``), else its still (``still_*.png``), else its last frame."""
    videos = sorted(p for p in folder.glob("*.mp4"))
    if videos:
        named = [p for p in videos if p.stem == folder.name]
        return (named or videos)[0]
    stills = sorted(folder.glob("still_*.png"))
    if stills:
        return stills[-1]
    frames = sorted((folder / "frames").glob("frame_*.png"))
    if frames:
        return frames[-1]
    raise FileNotFoundError(f"{folder}: no MP4, still or frame to show (run it with video or frames on)")


def frame_png(sim, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1], **picture) -> bytes:
    """The current frame of ``sim`` as PNG bytes (options: :class:`tcement.render.Renderer`'s)."""
    import imageio.v3 as iio

    from ..render import Renderer

    with Renderer(sim, width, height, **picture) as r:
        img = r.render(sim)
    return iio.imwrite("<bytes>", img, extension=".png")


def show(what, *, embed: bool = True, width: int | None = None, height: int | None = None, **picture) -> None:
    """Show ``what`` in the notebook: a run folder (its MP4; without one its still or last frame), an
    MP4, PNG or JPEG file, or a :class:`tcement.Simulation` (its current frame, rendered
    ``width`` x ``height``, default 640 x 360, with the picture options of
    :class:`tcement.render.Renderer`: style, camera, color_by, ...). ``embed``: put the video's bytes
    in the notebook (False: link the file). ``width`` also sets the displayed width of a file."""
    Image, Video, display = _display()
    if hasattr(what, "positions") and hasattr(what, "model"):
        w = DEFAULT_SIZE[0] if width is None else int(width)
        h = DEFAULT_SIZE[1] if height is None else int(height)
        display(Image(data=frame_png(what, w, h, **picture), format="png"))
        return
    if picture:
        raise TypeError(f"picture options ({', '.join(sorted(picture))}) apply to a simulation, not to a file")
    path = Path(what)
    if path.is_dir():
        path = _run_video(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or run folder")
    suffix = path.suffix.lower()
    if suffix == ".mp4":
        display(Video(str(path), embed=embed, width=width, height=height, html_attributes="controls loop"))
    elif suffix in PICTURES:
        display(Image(filename=str(path), width=width, height=height))
    else:
        raise ValueError(f"{path}: tc.show shows a run folder, an .mp4 or a picture ({', '.join(PICTURES)}), "
                         f"not {suffix or 'a file without a suffix'}")
