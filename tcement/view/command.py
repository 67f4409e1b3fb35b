"""``tcement view``: its options and what the command does with them.

Exit codes: 0 the window was closed (or the screenshot saved); 2 bad input or no display (one line
saying how to get frames without one); 1 the simulation blew up on the way to ``--until``.
"""

from __future__ import annotations

import re
import sys

from .display import NoDisplay, check_display

__all__ = ["add_parser", "cmd_view"]


def _size(text: str):
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text or "")
    if not m:
        raise ValueError(f"--size must be WIDTHxHEIGHT in pixels, such as 960x540, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def add_parser(sub, add_set) -> None:
    v = sub.add_parser(
        "view", help="run a config live in a window (pause, one frame, slow motion, free camera)",
        description="Build CONFIG's scene as `tcement run` does and run it live in a GGUI window, drawn as the "
                    "run draws its frames (renderer, style, camera rule, size). Keys: SPACE pause/resume, "
                    ". one frame, R restart, + / - time scale (down to 1/100), L / O lines / solid, C colour by "
                    "atom / fragment / cement zone / speed / link stretch, S save a PNG, V start/stop an MP4 of "
                    "what is shown, F frame the objects, H help, ESC quit. Mouse: left drag orbit, right drag "
                    "pan, middle drag zoom. S and V write into renders/<name>/view/. Needs a display "
                    "(DISPLAY); without one use `tcement run` (frames, MP4) or `tcement run --frame T`.")
    v.add_argument("config", metavar="CONFIG", help="YAML config file")
    add_set(v)
    v.add_argument("--until", type=float, metavar="T", help="step to T s after the release as fast as possible, "
                                                           "then pause there (with --screenshot: save and close)")
    v.add_argument("--screenshot", metavar="PATH", help="with --until: save what the window shows at T as a PNG "
                                                        "(never overwritten) and exit 0")
    v.add_argument("--size", metavar="WxH", help="window size in pixels (default output.resolution)")
    v.add_argument("--style", metavar="lines|solid", help="start in this style (default output.style)")
    v.add_argument("--color-by", metavar="MODE", help="start in this colour mode: atom (default), fragment, "
                                                      "cement_zone, speed or stretch")
    v.add_argument("--scale", type=float, default=1.0, metavar="S",
                   help="time scale at the start: simulated seconds per wall second (default 1, real time)")
    v.add_argument("--arch", choices=("cpu", "vulkan", "cuda"), help="Taichi backend (default: simulation.arch)")
    v.add_argument("-v", "--verbose", action="store_true", default=False,
                   help="also show Taichi's version banner (on stderr)")


def cmd_view(ns, err) -> int:
    """Run ``tcement view``; ``err`` prints one error line."""
    if ns.screenshot is not None and ns.until is None:
        err("view: --screenshot needs --until T (the moment to save)")
        return 2
    if not (ns.scale > 0) or ns.scale > 1e3:
        err(f"view: --scale must be a time scale > 0 (simulated seconds per wall second), got {ns.scale!r}")
        return 2
    try:
        size = _size(ns.size) if ns.size is not None else None
        check_display()  # before Taichi or the scene: a missing display costs nothing
    except NoDisplay as e:
        err(f"view: {e}")
        return 2
    except ValueError as e:
        err(f"view: {e}")
        return 2
    from ..config import load_config
    from . import view_config

    cfg = load_config(ns.config, ns.overrides)
    try:
        return view_config(cfg, until=ns.until, screenshot=ns.screenshot, size=size, arch=ns.arch, scale=ns.scale,
                           style=ns.style, color_by=ns.color_by)
    except NoDisplay as e:
        err(f"view: {e}")
        return 2
    except KeyboardInterrupt:
        print("tcement view: interrupted", file=sys.stderr)
        return 130
