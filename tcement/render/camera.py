"""Camera description and the maths GGUI uses with it (numpy only).

A camera is a position, a look-at point, an up vector and a vertical field of view in degrees
(SI metres). :func:`auto_camera` frames points (or a bounding box) in a 3/4 view from the front
(-y side; from the -x side when the points extend more along y), z up; :func:`swing_points` gives
the path of a pendulum's bob, so that the framing can include it. :func:`project` maps world points to pixel coordinates (top-left origin) with the same
look-at / perspective conventions as ``taichi.ui.Camera`` (vertical fov, aspect = W / H).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..transforms import as_vec3

DEFAULT_FOV = 40.0  # degrees, vertical
#: Direction from the scene centre towards the camera for the automatic 3/4 front view
#: (azimuth ~30 degrees off the -y axis, elevation ~20 degrees), z up.
VIEW_DIRECTION = np.array([0.50, -0.866, 0.40])
#: The same view turned to face a scene that is longer along y than along x (~30 degrees off -x).
SIDE_VIEW_DIRECTION = np.array([-0.866, -0.50, 0.40])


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


def camera_from(spec, lo: np.ndarray, hi: np.ndarray, aspect: float, points=None, pad: float = 0.0) -> Camera:
    """A :class:`Camera` from ``spec`` (None, a Camera, or a dict / object with ``position``,
    ``lookat`` (or ``look_at``), ``direction``, ``up``, ``fov``). Without a position the camera is
    :func:`auto_camera`'s, framing ``points`` (m, with ``pad`` m around each) or else the box
    [lo, hi], seen from ``direction`` (towards the camera) when one is given."""
    if isinstance(spec, Camera):
        return spec
    fov = DEFAULT_FOV
    pos = look = direction = None
    up = (0.0, 0.0, 1.0)
    if spec is not None:
        fov = _get(spec, "fov") or DEFAULT_FOV
        pos = _get(spec, "position", "pos", "eye")
        look = _get(spec, "lookat", "look_at", "target")
        direction = _get(spec, "direction")
        up = _get(spec, "up") or up
    if pos is None:
        auto = auto_camera(lo, hi, aspect, fov=fov, lookat=look, direction=direction, points=points, pad=pad,
                           up=up)
        return Camera(auto.position, auto.lookat, up, fov)
    if look is None:
        look = 0.5 * (np.asarray(lo, float) + np.asarray(hi, float))
    return Camera(pos, look, up, fov)


def default_direction(lo, hi) -> np.ndarray:
    """The automatic view direction for the box [lo, hi]: :data:`VIEW_DIRECTION`, or
    :data:`SIDE_VIEW_DIRECTION` when the box is longer along y than along x."""
    ext = np.asarray(hi, dtype=np.float64) - np.asarray(lo, dtype=np.float64)
    return SIDE_VIEW_DIRECTION.copy() if ext[1] > ext[0] else VIEW_DIRECTION.copy()


def auto_camera(lo, hi, aspect: float, fov: float = DEFAULT_FOV, lookat=None,
                direction=None, fill: float = 0.85, points=None, pad: float = 0.0, up=(0.0, 0.0, 1.0)) -> Camera:
    """Camera seeing the whole box [lo, hi] (m), or all ``points`` ((n, 3) m, each with a margin of
    ``pad`` m, e.g. its drawn radius), from ``direction`` (towards the camera; default
    :func:`default_direction`), ``up`` up.

    The camera sits at the nearest distance at which every point (the box's 8 corners without
    ``points``) falls inside the central ``fill`` fraction of both fields of view, looking at the
    point that centres them in the picture (or at ``lookat`` when one is given)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    fixed_look = lookat is not None
    c = 0.5 * (lo + hi) if lookat is None else _vec3(lookat, "lookat")
    if points is None:
        pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        pad = 0.0
    else:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if not len(pts) or not np.all(np.isfinite(pts)):
            raise ValueError("auto_camera: points must be a non-empty (n, 3) array of finite metres")
    pad = float(pad)
    if not (np.isfinite(pad) and pad >= 0):
        raise ValueError(f"auto_camera: pad must be >= 0 m, got {pad!r}")
    size = max(float(np.linalg.norm(hi - lo)), 1e-6)
    d = default_direction(lo, hi) if direction is None else _vec3(direction, "direction")
    if not np.linalg.norm(d) > 0:
        raise ValueError("camera direction must not be zero")
    d = d / np.linalg.norm(d)
    probe = Camera(c + size * d, c, up, fov)  # (raises if the direction is parallel to up)
    s, u, f = probe.basis()  # the same for every camera along d
    tv = np.tan(np.radians(fov) / 2.0)
    th = tv * aspect
    dist = size
    # Fit the distance, then re-centre the look-at point on the projected points (perspective
    # makes the near ones spread more), a few rounds.
    for _ in range(1 if fixed_look else 6):
        q = pts - c
        xc, yc, zc = q @ s, q @ u, q @ f
        dist = float(np.max(np.concatenate([(np.abs(xc) + pad) / (th * fill) - zc,
                                            (np.abs(yc) + pad) / (tv * fill) - zc])))
        r = float(np.max(np.linalg.norm(q, axis=1))) + pad
        dist = max(dist, 1.2 * r, 1e-3)  # never inside the points' ball; moderate perspective
        depth = dist + zc
        nx, ny = xc / (depth * th), yc / (depth * tv)
        mx, my = 0.5 * (nx.max() + nx.min()), 0.5 * (ny.max() + ny.min())
        if fixed_look or max(abs(mx), abs(my)) < 1e-3:
            break
        c = c + mx * th * dist * s + my * tv * dist * u
    return Camera(c + dist * d, c, up, fov)


def swing_points(pivot, bob, n: int = 16) -> np.ndarray:
    """(n, 3) points (m) on the path of a pendulum's bob released at rest at ``bob`` about
    ``pivot``: the arc in their vertical plane from ``bob`` down to the lowest point under the
    pivot (where the shipped scenes put what it hits); just ``bob`` when it hangs straight down."""
    pivot = np.asarray(pivot, dtype=np.float64)
    bob = np.asarray(bob, dtype=np.float64)
    v = bob - pivot
    length = float(np.linalg.norm(v))
    h = np.array([v[0], v[1], 0.0])
    hn = float(np.linalg.norm(h))
    if length == 0 or hn <= 1e-9 * length:
        return bob.reshape(1, 3)
    e = h / hn
    a = np.linspace(np.arctan2(hn, -v[2]), 0.0, int(n))[:, None]
    return pivot + length * (np.sin(a) * e - np.cos(a) * np.array([0.0, 0.0, 1.0]))


def project(points, camera: Camera, width: int, height: int):
    """World points (n, 3) m -> (px, py, depth): pixel coordinates with the origin at the top-left
    corner of the image (x right, y down; pixel centres at +0.5) and the distance in front of the
    camera along its axis (m, <= 0 behind it). Stacks of point sets (..., n, 3) give (..., n)
    arrays, each set computed exactly as it would be alone."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim < 3:
        p = p.reshape(-1, 3)
    h = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)
    cam = h @ camera.view_matrix().T
    clip = cam @ camera.projection_matrix(width / height).T
    w = clip[..., 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        nx = clip[..., 0] / w
        ny = clip[..., 1] / w
    px = (nx + 1.0) * 0.5 * width
    py = (1.0 - ny) * 0.5 * height
    return px, py, -cam[..., 2]


def projected_radius(points, radius, camera: Camera, height: int):
    """Approximate on-screen radius (pixels) of spheres of ``radius`` (m) at ``points``."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    s, u, f = camera.basis()
    depth = (p - camera.position) @ f
    t = np.tan(np.radians(camera.fov) / 2.0)
    return np.asarray(radius, dtype=np.float64) / np.maximum(depth, 1e-12) / t * 0.5 * height
