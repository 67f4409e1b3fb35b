"""Camera description and the maths GGUI uses with it (numpy only).

A camera is a position, a look-at point, an up vector and a vertical field of view in degrees
(SI metres). :func:`auto_camera` frames a bounding box in a 3/4 view from the front (-y side),
z up. :func:`project` maps world points to pixel coordinates (top-left origin) with the same
look-at / perspective conventions as ``taichi.ui.Camera`` (vertical fov, aspect = W / H).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..builder import as_vec3

DEFAULT_FOV = 40.0  # degrees, vertical
#: Direction from the scene centre towards the camera for the automatic 3/4 front view
#: (azimuth ~30 degrees off the -y axis, elevation ~20 degrees), z up.
VIEW_DIRECTION = np.array([0.50, -0.866, 0.40])


def _vec3(value, what: str) -> np.ndarray:
    return as_vec3(value, f"camera {what}", "m")


@dataclass
class Camera:
    """position, lookat (m), up (unit-free), fov (vertical, degrees), near/far clip (m; None: set
    from the distance to the look-at point)."""

    position: np.ndarray
    lookat: np.ndarray
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    fov: float = DEFAULT_FOV
    near: float | None = None
    far: float | None = None

    def __post_init__(self) -> None:
        self.position = _vec3(self.position, "position")
        self.lookat = _vec3(self.lookat, "lookat")
        self.up = _vec3(self.up, "up")
        self.fov = float(self.fov)
        if not 0.0 < self.fov < 180.0:
            raise ValueError(f"camera fov must be in (0, 180) degrees, got {self.fov!r}")
        dist = float(np.linalg.norm(self.lookat - self.position))
        if dist <= 0:
            raise ValueError("camera position and lookat must differ")
        fwd = (self.lookat - self.position) / dist
        if np.linalg.norm(np.cross(fwd, self.up)) < 1e-9 * max(1.0, np.linalg.norm(self.up)):
            raise ValueError(f"camera up {self.up.tolist()} must not be parallel to the view direction")
        if self.near is None:
            self.near = 0.01 * dist
        if self.far is None:
            self.far = 1000.0 * dist
        self.near, self.far = float(self.near), float(self.far)
        if not 0 < self.near < self.far:
            raise ValueError(f"camera clip planes must satisfy 0 < near < far, got {self.near}, {self.far}")

    @property
    def distance(self) -> float:
        return float(np.linalg.norm(self.lookat - self.position))

    def basis(self):
        """(right, true_up, forward) unit vectors."""
        f = self.lookat - self.position
        f = f / np.linalg.norm(f)
        s = np.cross(f, self.up)
        s = s / np.linalg.norm(s)
        u = np.cross(s, f)
        return s, u, f

    def view_matrix(self) -> np.ndarray:
        """4x4 world-to-camera matrix (column-vector convention, camera looks down -z)."""
        s, u, f = self.basis()
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = -m[:3, :3] @ self.position
        return m

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """4x4 OpenGL-style perspective matrix (column-vector convention); only x, y and w are
        used by :func:`project`, and they match GGUI's."""
        t = np.tan(np.radians(self.fov) / 2.0)
        n, fa = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0] = 1.0 / (aspect * t)
        m[1, 1] = 1.0 / t
        m[2, 2] = -(fa + n) / (fa - n)
        m[2, 3] = -2.0 * fa * n / (fa - n)
        m[3, 2] = -1.0
        return m

    def as_dict(self) -> dict:
        return {"position": self.position.tolist(), "lookat": self.lookat.tolist(), "up": self.up.tolist(),
                "fov": self.fov}


def _get(obj, *names):
    for nm in names:
        if isinstance(obj, dict):
            if obj.get(nm) is not None:
                return obj[nm]
        elif getattr(obj, nm, None) is not None:
            return getattr(obj, nm)
    return None


def camera_from(spec, lo: np.ndarray, hi: np.ndarray, aspect: float) -> Camera:
    """A :class:`Camera` from ``spec`` (None, a Camera, or a dict / object with ``position``,
    ``lookat`` (or ``look_at``), ``up``, ``fov``); missing parts come from :func:`auto_camera`
    on the box [lo, hi]."""
    if isinstance(spec, Camera):
        return spec
    fov = DEFAULT_FOV
    pos = look = None
    up = (0.0, 0.0, 1.0)
    if spec is not None:
        fov = _get(spec, "fov") or DEFAULT_FOV
        pos = _get(spec, "position", "pos", "eye")
        look = _get(spec, "lookat", "look_at", "target")
        up = _get(spec, "up") or up
    if pos is None:
        auto = auto_camera(lo, hi, aspect, fov=fov, lookat=look)
        return Camera(auto.position, auto.lookat, up, fov)
    if look is None:
        look = 0.5 * (np.asarray(lo, float) + np.asarray(hi, float))
    return Camera(pos, look, up, fov)


def auto_camera(lo, hi, aspect: float, fov: float = DEFAULT_FOV, lookat=None,
                direction=VIEW_DIRECTION, fill: float = 0.85) -> Camera:
    """Camera seeing the whole box [lo, hi] (m) from ``direction`` (towards the camera), z up.

    The camera sits at the nearest distance at which all 8 corners fall inside the central
    ``fill`` fraction of both fields of view, looking at the point that centres the projected
    box in the picture (or at ``lookat`` when one is given)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    fixed_look = lookat is not None
    c = 0.5 * (lo + hi) if lookat is None else _vec3(lookat, "lookat")
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    size = max(float(np.linalg.norm(hi - lo)), 1e-6)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    probe = Camera(c + size * d, c, (0.0, 0.0, 1.0), fov)
    s, u, f = probe.basis()  # the same for every camera along d
    tv = np.tan(np.radians(fov) / 2.0)
    th = tv * aspect
    dist = size
    # Fit the distance, then re-centre the look-at point on the projected box (perspective makes
    # the near corners spread more), a few rounds.
    for _ in range(1 if fixed_look else 6):
        q = corners - c
        xc, yc, zc = q @ s, q @ u, q @ f
        dist = float(np.max(np.concatenate([np.abs(xc) / (th * fill) - zc, np.abs(yc) / (tv * fill) - zc])))
        r = float(np.max(np.linalg.norm(q, axis=1)))
        dist = max(dist, 1.2 * r, 1e-3)  # never inside the box; moderate perspective
        depth = dist + zc
        nx, ny = xc / (depth * th), yc / (depth * tv)
        mx, my = 0.5 * (nx.max() + nx.min()), 0.5 * (ny.max() + ny.min())
        if fixed_look or max(abs(mx), abs(my)) < 1e-3:
            break
        c = c + mx * th * dist * s + my * tv * dist * u
    return Camera(c + dist * d, c, (0.0, 0.0, 1.0), fov)


def project(points, camera: Camera, width: int, height: int):
    """World points (n, 3) m -> (px, py, depth): pixel coordinates with the origin at the top-left
    corner of the image (x right, y down; pixel centres at +0.5) and the distance in front of the
    camera along its axis (m, <= 0 behind it)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    h = np.concatenate([p, np.ones((p.shape[0], 1))], axis=1)
    cam = h @ camera.view_matrix().T
    clip = cam @ camera.projection_matrix(width / height).T
    w = clip[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        nx = clip[:, 0] / w
        ny = clip[:, 1] / w
    px = (nx + 1.0) * 0.5 * width
    py = (1.0 - ny) * 0.5 * height
    return px, py, -cam[:, 2]


def projected_radius(points, radius, camera: Camera, height: int):
    """Approximate on-screen radius (pixels) of spheres of ``radius`` (m) at ``points``."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    s, u, f = camera.basis()
    depth = (p - camera.position) @ f
    t = np.tan(np.radians(camera.fov) / 2.0)
    return np.asarray(radius, dtype=np.float64) / np.maximum(depth, 1e-12) / t * 0.5 * height
