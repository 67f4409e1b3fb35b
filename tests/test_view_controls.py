"""The live viewer's controls without a window: the mouse camera's maths and the pacing
of steps per displayed frame (numpy only; no display, no Taichi kernels)."""

import numpy as np
import pytest

from tcement.render import Camera, project
from tcement.view.orbit import frame_points, orbit, pan, zoom
from tcement.view.pacing import SCALES, STEP_BUDGET, Pacer, scale_text

CAM = Camera((0.6, -1.0, 0.5), (0.0, 0.1, 0.2), (0, 0, 1), 40)


def test_orbit_turns_about_the_look_at_point_and_never_flips_over():
    c = orbit(CAM, 0.25, 0.0)  # a quarter of the window sideways
    assert np.allclose(c.lookat, CAM.lookat) and np.isclose(c.distance, CAM.distance)
    assert np.isclose(c.position[2], CAM.position[2])  # horizontal drag: same height
    a0 = np.arctan2(*(CAM.position - CAM.lookat)[[1, 0]])
    a1 = np.arctan2(*(c.position - c.lookat)[[1, 0]])
    assert np.isclose(abs(np.degrees(np.angle(np.exp(1j * (a1 - a0))))), 270 * 0.25)
    up = orbit(CAM, 0.0, 5.0)  # far past the top: stops short of it
    off = (up.position - up.lookat) / up.distance
    assert 0.99 < abs(off[2]) < 1.0 and np.isclose(up.distance, CAM.distance)
    assert orbit(orbit(CAM, 0.1, 0.0), -0.1, 0.0).position == pytest.approx(CAM.position)


def test_pan_keeps_the_point_under_the_cursor_and_zoom_the_look_at_point():
    w, h = 640, 360
    c = pan(CAM, 0.1, -0.05, w / h)
    assert np.allclose(c.position - CAM.position, c.lookat - CAM.lookat)  # both move together
    px0, py0, _ = project(CAM.lookat, CAM, w, h)
    px1, py1, _ = project(CAM.lookat, c, w, h)  # the old look-at point moved with the drag
    assert px1[0] - px0[0] == pytest.approx(0.1 * w) and py1[0] - py0[0] == pytest.approx(0.05 * h)
    z = zoom(CAM, 0.5)
    assert np.allclose(z.lookat, CAM.lookat) and z.distance < CAM.distance
    assert zoom(z, -0.5).distance == pytest.approx(CAM.distance)


def test_frame_points_puts_every_point_in_the_picture_from_the_same_side():
    pts = np.array([[2.0, 3.0, 0.0], [2.5, 3.2, 1.5], [1.8, 2.6, 0.4]])  # far outside CAM's view
    c = frame_points(CAM, pts, 16 / 9, pad=0.05)
    px, py, depth = project(pts, c, 640, 360)
    assert np.all(depth > 0) and np.all((px > 0) & (px < 640) & (py > 0) & (py < 360))
    d0 = (CAM.position - CAM.lookat) / CAM.distance
    d1 = (c.position - c.lookat) / c.distance
    assert d0 @ d1 == pytest.approx(1.0)


def test_pacer_takes_the_steps_of_the_time_scale_and_drops_what_it_cannot():
    p = Pacer(dt=1e-4, scale=0.5)
    assert p.scale == 0.5 and scale_text(p.scale) == "1/2"
    assert p.steps_for(0.02) == 100  # 0.02 s of wall time at 1/2: 0.01 s simulated
    p.record(0.0, 100, 0.001)  # a fast machine: 100k steps/s
    p.record(0.02, 100, 0.001)
    assert p.steps_for(0.02) == 100 and not p.behind
    sps, rtf = p.rates()
    assert sps == pytest.approx(1e5) and rtf == pytest.approx(100 * 1e-4 / 0.02)
    slow = Pacer(dt=1e-4, scale=1.0)
    slow.record(0.0, 10, 0.01)  # 1000 steps/s: 60 steps in a frame's stepping budget
    n = slow.steps_for(0.2)
    assert n == int(1000 * STEP_BUDGET) and slow.behind
    assert slow.steps_for(0.0) == 0  # the shortfall is dropped, not caught up later
    assert slow.steps_for(10.0) <= int(1000 * STEP_BUDGET)  # a long stall is not caught up either
    p = Pacer(dt=1e-4)
    for _ in range(20):
        p.slower()
    assert p.scale == SCALES[0] == 0.01 and scale_text(p.scale) == "1/100"
    for _ in range(20):
        p.faster()
    assert p.scale == SCALES[-1]
