"""Watch a simulation while it runs, in a GGUI window, or show its pictures in Jupyter.

* ``tcement view CONFIG`` (:func:`view_config`): the run of a config, live, with the run's
  renderer, styles and camera rule; keys and mouse are listed in the window (H).
* ``sim.view()`` (:func:`view`): the same for a simulation built in Python (blocking).
* ``v = tc.viewer(sim)`` (:class:`Viewer`): a passive window that a script updates with
  ``v.sync()`` after its own steps.
* ``tc.show(path_or_sim)`` (:func:`show`): a run folder's MP4, an MP4 or PNG file, or a
  simulation's current frame, inline in a notebook.

A window needs a display (:func:`check_display`); without one, :class:`NoDisplay` says how to get
frames instead (``tcement run``, ``--frame T``). Importing this package does not import Taichi.
"""

from __future__ import annotations

from .display import FRAMES_HINT, NoDisplay, check_display

__all__ = ["view", "view_config", "viewer", "Viewer", "show", "check_display", "NoDisplay", "FRAMES_HINT"]


def viewer(sim, **options):
    """A passive :class:`Viewer` of ``sim`` (options: see :class:`Viewer`)."""
    from .passive import Viewer

    return Viewer(sim, **options)


def view(sim, **options) -> int:
    """Show ``sim`` live in a window until it is closed (blocking): :func:`tcement.view.live.view`."""
    from .live import view as _view

    return _view(sim, **options)


def __getattr__(name):
    if name == "Viewer":
        from .passive import Viewer

        return Viewer
    if name == "show":
        from .notebook import show

        return show
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def view_config(cfg, *, until: float | None = None, screenshot=None, size=None, arch: str | None = None,
                scale: float = 1.0, style: str | None = None, color_by: str | None = None, log=None) -> int:
    """``tcement view``: build ``cfg``'s scene as ``tcement run`` does (construction stage
    included) and show its run live from the release, drawn as the run draws its frames (same
    size unless ``size`` (width, height) is given, style, camera rule). until / screenshot: as for
    :func:`view`; the frames are the run's (``output.fps``), the end is ``simulation.duration``.
    Returns the exit code."""
    from pathlib import Path

    from ..run.rendering import picture_of
    from ..run.schedule import frame_schedule, frames_until
    from ..scenes import build_scene
    from .live import LiveView

    from .live import check_times

    check_display()
    check_times(cfg.simulation.duration, until, screenshot)
    if screenshot is not None and Path(screenshot).exists():
        raise FileExistsError(f"{screenshot}: exists; tcement view does not overwrite it (remove it, or give "
                              "another --screenshot path)")
    pic = picture_of(cfg)
    if size is not None:
        pic["width"], pic["height"] = int(size[0]), int(size[1])
    if style is not None:
        pic["style"] = style
    if color_by is not None:
        pic["color_by"] = color_by
    from ..render.drawing import check_picture

    check_picture(pic["width"], pic["height"], pic["style"], pic.get("color_by", "atom"))
    sim = build_scene(cfg, arch=arch)
    try:
        spf, frame_dt, nframes = frame_schedule(cfg)
        from ..render.framing import scene_framing
        from ..run.rendering import playback_fps

        def framing():  # the run's camera rule, for the window's size
            return scene_framing(sim, pic["width"], pic["height"], pic["camera"], playback_fps(cfg.output),
                                 fps=cfg.output.fps)

        live = LiveView(sim, pic, steps_per_frame=spf, end_frame=nframes, scale=scale,
                        title=f"tcement view {cfg.name}", save_dir=Path("renders") / cfg.name / "view", name=cfg.name,
                        log=log, framing=framing)
        return live.run(until_frame=None if until is None else frames_until(until, frame_dt), screenshot=screenshot)
    finally:
        sim.close()
