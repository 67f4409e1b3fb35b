"""tcement view, sim.view(), the passive viewer: real GGUI windows on a virtual X server
(Xvfb, started here) driven with real key events (xdotool), their pictures compared with the
offscreen frames of the same moments.

Skipped with the reason where Xvfb, xdotool or Vulkan is missing (`make test` installs them).
"""

import ctypes
import json
import os
import re
import select
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "column_breaks_in_three.yaml"
W, H = 480, 270
#: the column, small and short; the same physics as the config (duration does not change the steps)
SETS = ["--set", f"output.resolution=[{W},{H}]", "--set", "simulation.duration=0.6"]


def _env(display=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               OPENBLAS_NUM_THREADS="1")
    if display is None:
        env.pop("DISPLAY", None)
    else:
        env["DISPLAY"] = display
    env.pop("WAYLAND_DISPLAY", None)
    return env


def tcement(*args, display=None, **kw):
    return subprocess.run([sys.executable, "-m", "tcement", *args], env=_env(display), capture_output=True, text=True,
                          **kw)


# --------------------------------------------------------------------------- no display (no X needed)
def test_without_a_display_view_exits_2_with_one_line(tmp_path):
    for display in (None, ":97"):  # no DISPLAY at all; a DISPLAY with no X server behind it
        p = tcement("view", str(CONFIG), display=display, cwd=tmp_path, timeout=60)
        assert p.returncode == 2, (display, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
        assert "tcement run" in lines[0] and "--frame T" in lines[0]
        assert ("neither DISPLAY nor WAYLAND_DISPLAY is set" if display is None else
                f"cannot open the display DISPLAY={display}") in lines[0]
        assert p.stdout == ""
    assert not any(tmp_path.iterdir())  # nothing built or written


def test_view_options_are_checked_before_anything_opens(tmp_path):
    p = tcement("view", str(CONFIG), "--screenshot", "x.png", display=":97", cwd=tmp_path, timeout=60)
    assert p.returncode == 2 and "--until" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    p = tcement("view", str(CONFIG), "--size", "big", display=":97", cwd=tmp_path, timeout=60)
    assert p.returncode == 2 and "--size" in p.stderr


# --------------------------------------------------------------------------- the virtual display
def _need(tool):
    if shutil.which(tool) is None:
        pytest.skip(f"{tool} is not installed (`make display` installs xvfb, xauth and xdotool)")


@pytest.fixture(scope="module")
def xdisplay():
    """A private Xvfb server for this module's windows: its DISPLAY string."""
    _need("Xvfb")
    _need("xdotool")
    from tcement.render import rendering_available

    ok, why = rendering_available()
    if not ok:
        pytest.skip(why)
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    ready, _, _ = select.select([r], [], [], 30)
    num = os.read(r, 32).decode().strip() if ready else ""
    try:
        if not num:
            pytest.fail("Xvfb did not start")
        yield f":{num}"
    finally:  # (the pipe stays open while the server runs: Xvfb writes its number again when it resets)
        proc.terminate()
        proc.wait(timeout=10)
        os.close(r)


@pytest.fixture(scope="module")
def run_frames(xdisplay, tmp_path_factory):
    """The offscreen frames of `tcement run` of the same config: frames/frame_00000.png ... (one a
    frame of the run, the release first)."""
    out = tmp_path_factory.mktemp("run") / "column"
    p = tcement("run", str(CONFIG), *SETS, "--set", "simulation.duration=0.4", "--set", "output.video=false",
                "--set", "output.plots=false", "--out", str(out), "--quiet", timeout=600)
    assert p.returncode == 0, p.stderr
    return out / "frames"


def read_png(path):
    import imageio.v3 as iio

    return np.asarray(iio.imread(path))[..., :3].astype(int)


def panel_box(shown, offscreen):
    """The box (x0, x1, y0, y1) where the two pictures differ, and the number of differing pixels."""
    d = np.abs(shown - offscreen).max(axis=2) > 0
    ys, xs = np.nonzero(d)
    if not len(xs):
        return None, 0
    return (xs.min(), xs.max(), ys.min(), ys.max()), int(d.sum())


def assert_matches_but_the_panel(shown, offscreen):
    """The window's picture equals the offscreen frame everywhere but under the panel (top left),
    and the panel is there."""
    from tcement.view.window import PANEL_MARGIN, PANEL_WIDTH, panel_height

    assert shown.shape == offscreen.shape == (H, W, 3)
    box, n = panel_box(shown, offscreen)
    assert box is not None and n > 2000, "the panel is missing"
    x0, x1, y0, y1 = box
    text = (shown[y0:y1 + 1, x0:x1 + 1] > 200).all(axis=2).sum()  # light glyphs on the dark panel
    assert text > 1500, f"the panel shows no status lines ({text} text pixels)"
    assert x0 >= PANEL_MARGIN - 1 and y0 >= PANEL_MARGIN - 1
    assert x1 <= PANEL_MARGIN + PANEL_WIDTH and y1 <= PANEL_MARGIN + panel_height(12), box
    # and the scene itself is in the picture, outside the panel: not a blank window
    assert np.abs(offscreen[:, PANEL_WIDTH + 2 * PANEL_MARGIN:] - offscreen[0, -1]).max() > 60


#: what Viewer._next_line returns once the viewer's stderr has closed
EOF = object()


class Viewer:
    """A `tcement view` process on the virtual display, read line by line, driven with xdotool."""

    def __init__(self, display, cwd, *args):
        self.display = display
        # stderr is read as raw bytes from its descriptor: a buffered readline() after select() would
        # leave the lines it read ahead in Python's buffer, unseen until the viewer writes again
        self.proc = subprocess.Popen([sys.executable, "-m", "tcement", "view", str(CONFIG), *SETS, *args],
                                     env=_env(display), cwd=cwd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                     bufsize=0)
        self.lines = []
        self._pending = b""  # read from stderr, not yet a whole line
        self.window = self._xdotool("search", "--sync", "--onlyvisible", "--name", "tcement view", timeout=240)
        self.window = self.window.split()[0]
        # keys go to the focused window: give it the focus (no window manager gives it here)
        self._xdotool("windowfocus", "--sync", self.window)
        # its first frames compile for seconds: H (help) until it answers, so no later key waits on them
        sent = 0
        for _ in range(30):
            self.key("h")
            sent += 1
            answer = self.expect(r"help (shown|hidden)", timeout=5, fail=False)
            if answer:
                break
        for _ in range(sent - 1):  # every H sent is answered, in order: the last answer is the state
            answer = self.expect(r"help (shown|hidden)")
        if answer and answer.group(1) == "shown":
            self.press("h", r"help hidden")

    def _xdotool(self, *args, timeout=30):
        p = subprocess.run(["xdotool", *args], env=_env(self.display), capture_output=True, text=True,
                           timeout=timeout)
        assert p.returncode == 0, p.stderr
        return p.stdout

    def key(self, name):
        self._xdotool("key", "--window", self.window, name)

    def expect(self, pattern, timeout=120, fail=True):
        """The next stderr line matching ``pattern`` (a regex), as a match (None after ``timeout`` s
        when not ``fail``)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            line = self._next_line(min(1.0, max(end - time.monotonic(), 0.0)))
            if line is None:  # nothing new within that second
                assert self.proc.poll() is None, "\n".join(self.lines)
                continue
            if line is EOF:
                break
            self.lines.append(line)
            m = re.search(pattern, line)
            if m:
                return m
        if not fail:
            return None
        pytest.fail(f"no line matching {pattern!r}; got:\n" + "\n".join(self.lines))

    def _next_line(self, wait):
        """The next whole line of stderr (without its newline); None when none came within ``wait``
        seconds; EOF when stderr has closed and nothing is left."""
        while b"\n" not in self._pending:
            ready, _, _ = select.select([self.proc.stderr], [], [], wait)
            if not ready:
                return None
            chunk = os.read(self.proc.stderr.fileno(), 65536)
            if not chunk:
                if not self._pending:
                    return EOF
                self._pending += b"\n"
                break
            self._pending += chunk
        line, self._pending = self._pending.split(b"\n", 1)
        return line.decode(errors="replace").rstrip()

    def press(self, key, pattern):
        self.key(key)
        return self.expect(pattern)

    def close_button(self):
        """What a window manager sends when the window's close button is clicked (WM_DELETE_WINDOW)."""
        send_wm_delete(self.display, int(self.window))

    def wait(self, timeout=60):
        rc = self.proc.wait(timeout=timeout)
        rest = self._pending + self.proc.stderr.read()
        self._pending = b""
        self.lines += rest.decode(errors="replace").splitlines()
        return rc


def send_wm_delete(display, window):
    x = ctypes.CDLL("libX11.so.6")
    x.XOpenDisplay.restype = ctypes.c_void_p
    x.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x.XInternAtom.restype = ctypes.c_ulong
    x.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
    x.XSendEvent.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_long, ctypes.c_void_p]
    x.XFlush.argtypes = [ctypes.c_void_p]
    x.XCloseDisplay.argtypes = [ctypes.c_void_p]

    class ClientMessage(ctypes.Structure):
        _fields_ = [("type", ctypes.c_int), ("serial", ctypes.c_ulong), ("send_event", ctypes.c_int),
                    ("display", ctypes.c_void_p), ("window", ctypes.c_ulong), ("message_type", ctypes.c_ulong),
                    ("format", ctypes.c_int), ("data", ctypes.c_long * 5), ("pad", ctypes.c_long * 12)]

    dpy = x.XOpenDisplay(display.encode())
    assert dpy
    ev = ClientMessage(type=33, window=window, message_type=x.XInternAtom(dpy, b"WM_PROTOCOLS", 0), format=32)
    ev.data[0] = x.XInternAtom(dpy, b"WM_DELETE_WINDOW", 0)
    x.XSendEvent(dpy, window, 0, 0, ctypes.byref(ev))
    x.XFlush(dpy)
    x.XCloseDisplay(dpy)


# --------------------------------------------------------------------------- the window, for real
def test_view_until_screenshot_is_the_run_frame_of_that_moment_but_the_panel(xdisplay, run_frames, tmp_path):
    """`tcement view CONFIG --until T --screenshot PATH` exits 0 with the window's picture at T: the
    frame `tcement run` draws at T (after the pendulum's impact), everywhere but under the panel."""
    shot = tmp_path / "at_0.36.png"
    p = tcement("view", str(CONFIG), *SETS, "--until", "0.36", "--screenshot", str(shot), display=xdisplay,
                cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr
    assert re.search(r"saved .*at_0\.36\.png \(t = 0\.3600 s, step 3600\)", p.stderr), p.stderr
    assert_matches_but_the_panel(read_png(shot), read_png(run_frames / "frame_00009.png"))
    # never overwritten
    again = tcement("view", str(CONFIG), *SETS, "--until", "0.36", "--screenshot", str(shot), display=xdisplay,
                    cwd=tmp_path, timeout=120)
    assert again.returncode == 2 and "exists" in again.stderr


def test_keys_pause_one_frame_time_scale_style_and_a_png_of_that_frame(xdisplay, run_frames, tmp_path):
    """Key presses on the window: SPACE pauses (and stays paused), . steps to the next frame of the
    run, - and + change the time scale, O and L switch the style, C the colours, S saves what the
    window shows (the run's frame of that moment but the panel), ESC quits with exit code 0."""
    v = Viewer(xdisplay, tmp_path, "--scale", "0.02")  # slow motion from the start: the run's first frames
    for _ in range(6):  # pause between two frames of the run (the first frames of the window compile for seconds)
        time.sleep(1.0)
        paused = v.press("space", r"paused at t = ([\d.]+) s \(step (\d+)\)")
        step_paused = int(paused.group(2))
        if step_paused % 400:
            break
        v.press("space", r"running at")
    assert step_paused % 400 != 0, "test set-up: pause between two frames"
    one = v.press("period", r"one frame: t = ([\d.]+) s \(step (\d+), frame (\d+)\)")
    step, frame = int(one.group(2)), int(one.group(3))
    assert step == 400 * frame and step > step_paused and frame <= 10  # 400 steps a frame (25 fps, dt 1e-4 s)
    assert v.press("minus", r"time scale (\S+)").group(1) == "1/100"
    assert v.press("minus", r"time scale (\S+)").group(1) == "1/100"  # the slowest
    assert v.press("plus", r"time scale (\S+)").group(1) == "1/50"
    assert v.press("plus", r"time scale (\S+)").group(1) == "1/20"
    assert v.press("o", r"style (\w+)").group(1) == "solid"
    assert v.press("c", r"colour by (.+)").group(1) == "fragment"
    assert v.press("l", r"style (\w+)").group(1) == "lines"
    assert v.press("c", r"colour by (.+)").group(1) == "cement zone"
    for _ in range(3):  # speed, stretch, atom
        v.press("c", r"colour by")
    saved = v.press("s", r"saved (\S+) \(t = ([\d.]+) s, step (\d+)\)")
    assert int(saved.group(3)) == step  # still paused where . left it
    time.sleep(1.0)
    later = v.press("s", r"saved (\S+) \(t = ([\d.]+) s, step (\d+)\)")
    assert int(later.group(3)) == step
    # V records what is shown (an MP4 of the window's size), V again stops and says how many frames
    v.press("v", r"recording (\S+\.mp4)")
    time.sleep(1.0)
    rec = v.press("v", r"recorded (\S+\.mp4) \((\d+) frames")
    # the mouse: a left drag orbits the camera (the picture changes), F frames the objects again
    v._xdotool("mousemove", "--window", v.window, str(W - 60), str(H - 40))
    v._xdotool("mousedown", "1")
    for k in range(1, 11):  # 300 px in ten motions: a turn well clear of the thresholds below, under load too
        v._xdotool("mousemove", "--window", v.window, str(W - 60 - 30 * k), str(H - 40))
        time.sleep(0.1)
    v._xdotool("mouseup", "1")
    time.sleep(0.3)
    turned = v.press("s", r"saved (\S+) \(t = ([\d.]+) s, step (\d+)\)")
    v.press("f", r"framed the objects")
    # R goes back to the release (still paused): . then steps to the run's first frame
    v.press("r", r"restarted from the start")
    assert int(v.press("period", r"one frame: t = [\d.]+ s \(step (\d+)").group(1)) == 400
    v.key("Escape")
    assert v.wait() == 0, "\n".join(v.lines)
    from tcement.video import read_video_info

    info = read_video_info(tmp_path / rec.group(1))
    assert (info["width"], info["height"]) == (W, H) and info["frames"] == int(rec.group(2)) > 5
    offscreen = read_png(run_frames / f"frame_{frame:05d}.png")
    moved = np.abs(read_png(tmp_path / turned.group(1)) - offscreen).max(axis=2)
    # what the panel covers: where the unturned screenshot differs from the run's frame (the run's
    # camera rule frames the column near the middle, partly under the panel's lines)
    (x0, x1, y0, y1), _ = panel_box(read_png(tmp_path / saved.group(1)), offscreen)
    moved[y0:y1 + 1, x0:x1 + 1] = 0
    # (the drag turns the view by a few degrees here: xdotool's motions come in few GGUI frames)
    assert (moved > 60).sum() > 100 and (moved > 15).sum() > 3000, ((moved > 60).sum(), (moved > 15).sum())
    first, second = tmp_path / saved.group(1), tmp_path / later.group(1)
    assert first != second and first.parent == tmp_path / "renders" / "column_breaks_in_three" / "view"
    assert_matches_but_the_panel(read_png(first), read_png(run_frames / f"frame_{frame:05d}.png"))
    assert_matches_but_the_panel(read_png(second), read_png(run_frames / f"frame_{frame:05d}.png"))


PASSIVE = textwrap.dedent("""
    import json, sys
    import numpy as np
    import tcement as tc
    from tcement.render import Renderer
    import imageio.v3 as iio

    out = sys.argv[1]
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81))
    b.add_ground(height=0.0, stiffness=2000.0, damping=1.0)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.1
    ids = b.add_masses(corners + [0.0, 0.0, 0.15], 0.01, atom=0)
    d = np.linalg.norm(corners[:, None] - corners[None], axis=2)
    i, j = np.nonzero(np.triu((np.abs(d - 0.1) < 1e-9) | (np.abs(d - 0.1 * np.sqrt(3)) < 1e-9)))
    b.add_links(np.stack([ids[i], ids[j]], 1), tc.ViscoElastic(stiffness=50.0, damping=0.01))
    sim = b.finalize(dt=1e-4, precision="f64")
    W, H = %d, %d
    # blocking: sim.view() to a moment, screenshot, closed
    rc = sim.view(width=W, height=H, until=0.04, screenshot=out + "/view.png")
    assert rc == 0 and sim.steps == 400, (rc, sim.steps)
    # passive: the script steps, the viewer shows
    x_open = sim.positions()
    with tc.viewer(sim, width=W, height=H) as v:
        for k in range(10):
            sim.step(100)
            assert v.sync() and v.is_running()
        v.screenshot(out + "/passive.png")
        snap, t_shot = sim.get_state(), sim.steps
        print("looping", flush=True)
        syncs = 0
        while v.is_running():  # until the window's close button
            sim.step(10)
            v.sync()
            syncs += 1
        assert not v.sync()
    assert not v.is_running()
    v.close()  # a second close does nothing
    sim.set_state(snap)
    with Renderer(sim, W, H, positions=x_open) as r:
        iio.imwrite(out + "/offscreen.png", r.render(sim))
    print(json.dumps({"shot_step": t_shot, "syncs_after": syncs, "fell": float(x_open[ids, 2].mean() - sim.positions()[ids, 2].mean())}))
""") % (W, H)


def test_passive_viewer_follows_the_script_and_closes_cleanly(xdisplay, tmp_path):
    """sim.view(until=, screenshot=) returns 0 at that frame; tc.viewer(sim) shows what the script
    stepped (its screenshot is the offscreen frame of that state but the panel), keeps running
    until the window's close button is pressed, then is_running() is False and sync() returns False;
    the process exits 0 without an error."""
    script = tmp_path / "passive.py"
    script.write_text(PASSIVE)
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)], env=_env(xdisplay), cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = "-"
        while line and line.strip() != "looping":  # (Taichi's banner comes first)
            line = proc.stdout.readline()
        assert line.strip() == "looping", proc.stderr.read()
        win = subprocess.run(["xdotool", "search", "--onlyvisible", "--name", "tcement viewer"], env=_env(xdisplay),
                             capture_output=True, text=True, timeout=30).stdout.split()
        assert len(win) == 1
        time.sleep(0.5)
        send_wm_delete(xdisplay, int(win[0]))
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    res = json.loads(out.strip().splitlines()[-1])
    assert res["shot_step"] == 1400 and res["syncs_after"] > 0
    assert res["fell"] > 0.001  # the cube fell while shown: the viewer saw a moving scene
    assert_matches_but_the_panel(read_png(tmp_path / "passive.png"), read_png(tmp_path / "offscreen.png"))
    assert (tmp_path / "view.png").stat().st_size > 1000


def test_closing_the_window_ends_tcement_view_with_0(xdisplay, tmp_path):
    v = Viewer(xdisplay, tmp_path, "--scale", "0.05")
    v.press("space", r"paused at")
    v.close_button()
    assert v.wait() == 0, "\n".join(v.lines)
    assert not any("Traceback" in ln for ln in v.lines)
