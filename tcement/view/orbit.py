"""Mouse camera of the viewer (numpy only): orbit about the look-at point, pan, zoom, and frame
points again, on :class:`tcement.render.Camera`.

Mouse motions come as fractions of the window (GGUI's cursor position: x right, y up, 0..1).
Orbiting turns the camera about the vertical axis through the look-at point (horizontal motion)
and tilts it (vertical motion; never over the top or under the bottom); panning moves the camera
and its look-at point together in the picture's plane so that the point under the cursor stays
under it; zooming changes the distance to the look-at point.
"""

from __future__ import annotations

import numpy as np

from ..render import Camera, auto_camera

#: Degrees of turn for a drag across the whole window.
ORBIT_DEGREES = 270.0
#: Closest to straight up or down the camera may tilt (degrees from the vertical).
MIN_POLAR_DEGREES = 2.0
#: Distance factor for a drag of the whole window height (up: closer).
ZOOM_PER_HEIGHT = 6.0


def _up_axis(camera: Camera) -> np.ndarray:
    u = np.asarray(camera.up, dtype=np.float64)
    return u / np.linalg.norm(u)


def orbit(camera: Camera, dx: float, dy: float) -> Camera:
    """``camera`` turned about its look-at point by a drag of (dx, dy) window fractions."""
    up = _up_axis(camera)
    off = camera.position - camera.lookat
    r = float(np.linalg.norm(off))
    yaw = -np.radians(ORBIT_DEGREES) * dx
    c, s = np.cos(yaw), np.sin(yaw)
    # Rodrigues' rotation of the offset about the up axis
    off = off * c + np.cross(up, off) * s + up * float(up @ off) * (1.0 - c)
    polar = np.arccos(np.clip(float(up @ off) / r, -1.0, 1.0))
    lim = np.radians(MIN_POLAR_DEGREES)
    new_polar = float(np.clip(polar + np.radians(ORBIT_DEGREES) * 0.5 * dy, lim, np.pi - lim))
    horiz = off - up * float(up @ off)
    hn = float(np.linalg.norm(horiz))
    e = horiz / hn if hn > 1e-12 else np.cross(up, camera.basis()[0])
    off = r * (np.cos(new_polar) * up + np.sin(new_polar) * e)
    return Camera(camera.lookat + off, camera.lookat, camera.up, camera.fov)


def pan(camera: Camera, dx: float, dy: float, aspect: float) -> Camera:
    """``camera`` and its look-at point moved so that what was under the cursor follows a drag of
    (dx, dy) window fractions (exact at the look-at point's depth)."""
    s, u, _ = camera.basis()
    half_h = camera.distance * np.tan(np.radians(camera.fov) / 2.0)
    move = -(dx * 2.0 * half_h * aspect) * s - (dy * 2.0 * half_h) * u
    return Camera(camera.position + move, camera.lookat + move, camera.up, camera.fov)


def zoom(camera: Camera, dy: float) -> Camera:
    """``camera`` moved towards its look-at point (dy > 0, a drag upwards) or away from it."""
    f = float(np.exp(-dy * np.log(ZOOM_PER_HEIGHT)))
    off = camera.position - camera.lookat
    return Camera(camera.lookat + off * f, camera.lookat, camera.up, camera.fov)


def frame_points(camera: Camera, points, aspect: float, pad: float = 0.0) -> Camera:
    """A camera looking from ``camera``'s direction that frames ``points`` ((n, 3) m, each with
    ``pad`` m around it) as the automatic camera does."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        return camera
    direction = camera.position - camera.lookat
    got = auto_camera(pts.min(axis=0) - pad, pts.max(axis=0) + pad, aspect, fov=camera.fov, direction=direction,
                      points=pts, pad=pad, up=camera.up)
    return Camera(got.position, got.lookat, camera.up, camera.fov)
