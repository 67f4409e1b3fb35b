"""A warm process's pictures: the hidden GGUI window outlives its last renderer, so the next
renderer of its size (a sweep worker's next cell, a second run in one process, a notebook cell
run again) opens no window and compiles no kernel, and draws the pictures a fresh process draws;
a still-only run moves the drawing's camera once, for the still, not at every frame.

Skipped only where :func:`tcement.render.rendering_available` says there is no Vulkan."""

import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from tcement.render import Renderer, rendering_available
from tcement.render.window import SharedWindow
from test_render import CUBE_CAMERA, cube_sim

OK, WHY = rendering_available()
pytestmark = pytest.mark.skipif(not OK, reason=WHY)

# a cube dropped on the ground, its frames drawn small
DROP = {"name": "drop", "scene": {"blocks": [{"atom": {"type": "cube", "mesh": 0.02, "mass": 0.01, "stiffness": 2000,
                                                        "damping": 0.5}, "position": [0.0, 0.0, 0.05]}]},
        "cement": {"enabled": False}, "simulation": {"dt": 2.0e-4, "duration": 0.12, "threads": 1},
        "output": {"resolution": [96, 64], "fps": 25, "plots": False}}


def test_a_renderer_after_another_of_its_size_opens_no_window_and_compiles_nothing(compiled_kernels):
    from tcement import runtime

    sim = cube_sim()
    try:
        with Renderer(sim, 72, 56, camera=CUBE_CAMERA) as r:
            first = r.render(sim)
        assert SharedWindow.idle() and SharedWindow.entry["size"] == (72, 56)
        opened = SharedWindow.opened
        compiled_kernels.clear()
        with Renderer(sim, 72, 56, camera=CUBE_CAMERA, style="solid") as r:
            r.render(sim)
        with Renderer(sim, 72, 56, camera=CUBE_CAMERA) as r:
            again = r.render(sim)
        assert SharedWindow.opened == opened and compiled_kernels == []
        assert np.array_equal(again, first)
        with Renderer(sim, 88, 56, camera=CUBE_CAMERA) as r:  # another size: the window is opened again
            r.render(sim)
        assert SharedWindow.opened == opened + 1 and SharedWindow.entry["size"] == (88, 56)
        threads = runtime.current()[1]
    finally:
        sim.close()
    # Taichi initialised again: the window of the old program is closed, not reused
    runtime.ensure("cpu", threads=2 if threads == 1 else 1)
    sim = cube_sim()
    try:
        with Renderer(sim, 88, 56, camera=CUBE_CAMERA) as r:
            r.render(sim)
        assert SharedWindow.opened == opened + 2
    finally:
        sim.close()


def test_two_runs_in_one_process_draw_the_frames_of_a_fresh_process(tmp_path, compiled_kernels, monkeypatch):
    from tcement.config import parse_config
    from tcement.render.drawing import SceneDrawing
    from tcement.run import run

    cfg_file = tmp_path / "drop.yaml"
    cfg_file.write_text(yaml.safe_dump(DROP))
    fresh = tmp_path / "fresh"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "tcement.cli", "run", str(cfg_file), "--out", str(fresh),
                        "--frames-only", "--quiet"], capture_output=True, text=True, env=env, timeout=240)
    assert p.returncode == 0, p.stderr
    want = {f.name: f.read_bytes() for f in sorted((fresh / "frames").glob("frame_*.png"))}
    assert len(want) == 4  # frames 0 .. 3, 0.04 s apart

    cfg = parse_config(DROP, source="<drop>")
    run(cfg, tmp_path / "one", frames=True, video=False)
    opened = SharedWindow.opened
    compiled_kernels.clear()
    run(cfg, tmp_path / "two", frames=True, video=False)
    assert SharedWindow.opened == opened and compiled_kernels == []  # the second run's renderer starts warm
    for out in ("one", "two"):
        got = {f.name: f.read_bytes() for f in sorted((tmp_path / out / "frames").glob("frame_*.png"))}
        assert got == want, out

    # a still alone: the drawing follows the camera once, for the still, which is the last frame
    moved = []
    real = SceneDrawing.set_camera
    monkeypatch.setattr(SceneDrawing, "set_camera", lambda self, cam: (moved.append(cam), real(self, cam))[1])
    s = run(cfg, tmp_path / "still", still_at=0.12)
    assert len(moved) == 1
    assert (tmp_path / "still" / "still_0.120.png").read_bytes() == want["frame_00003.png"]
    assert s["frames"] == 4 and SharedWindow.opened == opened
