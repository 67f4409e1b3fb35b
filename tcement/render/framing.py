"""The camera rule of a run (numpy only): every visible mass of every frame stays in the picture.

:class:`Framing` is fed the positions (and velocities) of each frame in turn and returns that
frame's :class:`~tcement.render.camera.Camera`. The view direction and the field of view are fixed
at the first frame, so a camera is its position alone, and "a point p is inside the central
fraction F of the picture" is four linear inequalities ``n_k . p <= n_k . P`` in the camera position
``P``, one per side of the picture, whose normals ``n_k`` are fixed. The rule keeps the *envelope*
of what has to be seen so far as the largest ``n_k . p`` over it (its support along the four
normals; exact, however many points, and it only grows):

* the visible masses of every frame up to now, each with the radius it is drawn with; the
  pendulum bob's whole swing and its pivot; the ceiling slab; a patch of the ground around the
  masses that reach it (:data:`GROUND_MARGIN` of the first frame's size on each side; not around
  those resting on it since the first frame, such as a wall's bottom row, which show the ground
  they stand on themselves);
* where each moving mass will be :data:`AHEAD_S` seconds of video later (:meth:`Framing.ahead`:
  a ballistic flight under gravity, stopped at the ground, at most :data:`AHEAD_MAX` times the
  first frame's size away), so the camera starts widening before a falling or flying piece gets
  to the edge.

Each frame the target is the closest camera that holds the envelope in :data:`FILL_TARGET` of the
picture each way, centred (a closed form: see :meth:`Framing.goal`). The camera moves towards it
by an exponential step with the time constant :data:`SMOOTH_S` seconds *of video* (slow motion stays
smooth), and further only as far as needed (solved exactly, the constraints being linear) to keep
every mass of this frame within :data:`FILL_LIMIT` of the picture. So it widens continuously,
never jumps between frames (it goes only as fast as the masses it keeps), never zooms back in, and
a mass drawn at frame ``k`` projects inside the picture of frame ``k``. A camera given with a
position is fixed and wins over the rule; a given look-at point is kept (only the distance moves).
"""

from __future__ import annotations

import math

import numpy as np

from .camera import DEFAULT_FOV, Camera, default_direction, project

#: Fraction of the picture (each way, from its centre) the envelope fills in the target view.
FILL_TARGET = 0.8
#: No mass of a frame is drawn beyond this fraction of the picture (each way, from its centre).
FILL_LIMIT = 0.96
#: Time constant (s of video) with which the camera follows its target.
SMOOTH_S = 0.4
#: Half-width of the patch of ground framed around masses that reach it, as a fraction of the
#: size (box diagonal) of what the first frame shows.
GROUND_MARGIN = 0.15
#: How far ahead (s of video) the envelope takes in where the moving masses are going.
AHEAD_S = 0.4
#: The look-ahead goes at most this many times the first frame's size (box diagonal) from a mass.
AHEAD_MAX = 1.0
#: The camera stays in front of the envelope's nearest point by at least this fraction of the
#: envelope's depth (moderate perspective).
CLEARANCE = 0.5


def inside(camera: Camera, points, width: int, height: int, fill: float = 1.0) -> bool:
    """Whether every point projects in front of ``camera`` and within the central ``fill``
    fraction of a ``width`` x ``height`` picture."""
    px, py, depth = project(points, camera, width, height)
    nx = np.abs(2.0 * px / width - 1.0)
    ny = np.abs(2.0 * py / height - 1.0)
    return bool(np.all(depth > camera.near) and np.all(nx <= fill) and np.all(ny <= fill))


def camera_record(camera: Camera) -> dict:
    """The camera as summary.json writes it for each frame."""
    return {"position": [float(v) for v in camera.position], "lookat": [float(v) for v in camera.lookat],
            "up": [float(v) for v in camera.up], "fov_deg": float(camera.fov)}


class Framing:
    """The per-frame camera (see the module docstring).

    visible: (N,) bool, the masses that are drawn; pad: scalar or (N,) m, at least the radius
    each is drawn with; width, height: the picture (pixels); spec: None or a dict with
    ``direction`` (towards the camera), ``lookat`` (kept fixed), ``up``, ``fov`` (degrees), or
    with ``position`` (a fixed camera: the rule is off), or a :class:`Camera` (fixed);
    ground: None or (height m, (N,) or scalar contact radius m at which a mass touches it);
    extras: (k, 3) points (m) to show from the first frame on (a pendulum's swing, a ceiling);
    playback_fps: frames per second of the video (the smoothing is in video time); fps: frames
    per second of simulated time; movers: (N,) bool, the masses whose flight the look-ahead
    follows (default none: no look-ahead); gravity: m/s^2."""

    def __init__(self, visible, pad, width: int, height: int, spec=None, ground=None, extras=None,
                 playback_fps: float = 25.0, fps: float | None = None, movers=None, gravity=(0.0, 0.0, -9.81)):
        self.visible = np.asarray(visible, dtype=bool).reshape(-1)
        if not self.visible.any():
            self.visible = np.ones_like(self.visible)
        pad = np.asarray(pad, dtype=np.float64)
        self.pad = np.broadcast_to(pad, self.visible.shape)[self.visible].copy() if pad.ndim \
            else np.full(int(self.visible.sum()), float(pad))
        self.width, self.height = int(width), int(height)
        self.aspect = self.width / self.height
        self.extras = np.zeros((0, 3)) if extras is None else np.asarray(extras, dtype=np.float64).reshape(-1, 3)
        self.ground = None
        if ground is not None:
            gh, gr = ground
            gr = np.asarray(gr, dtype=np.float64)
            self.ground = (float(gh), np.broadcast_to(gr, self.visible.shape)[self.visible].copy() if gr.ndim
                           else np.full(int(self.visible.sum()), float(gr)))
        self.alpha = 1.0 - math.exp(-1.0 / (SMOOTH_S * float(playback_fps)))
        # the look-ahead: AHEAD_S of video in simulated seconds
        self.horizon = AHEAD_S * float(playback_fps) / float(fps if fps is not None else playback_fps)
        self.movers = (np.zeros(self.visible.shape, bool) if movers is None
                       else np.asarray(movers, dtype=bool).reshape(-1) & self.visible)
        self.gravity = np.asarray(gravity, dtype=np.float64).reshape(3)
        self.fixed: Camera | None = None
        self._fixed_at = None  # (position, lookat or None): a fixed camera placed at the first frame
        self.fov, self.up, self.lookat, self.direction = DEFAULT_FOV, np.array([0.0, 0.0, 1.0]), None, None
        if isinstance(spec, Camera):
            self.fixed = spec
        elif spec is not None:
            get = spec.get if isinstance(spec, dict) else lambda k: getattr(spec, k, None)
            self.fov = float(get("fov") or DEFAULT_FOV)
            if get("up") is not None:
                self.up = np.asarray(get("up"), dtype=np.float64)
            if get("lookat") is not None:
                self.lookat = np.asarray(get("lookat"), dtype=np.float64)
            if get("direction") is not None:
                self.direction = np.asarray(get("direction"), dtype=np.float64)
            if get("position") is not None:
                self._fixed_at = (np.asarray(get("position"), dtype=np.float64), self.lookat)
        self.h = None  # the envelope's support along the target normals (4,)
        self.zlo = self.zhi = None  # and its depth range along the view axis
        self.position = None
        self.size0 = self.margin = 0.0
        self.resting = None  # (visible,) bool: on the ground at every frame so far (no patch around them)
        self.camera: Camera | None = self.fixed
        self.frames = 0

    # ------------------------------------------------------------------ geometry
    def _set_axes(self, normalize: bool = True) -> None:
        """The camera's axes (right s, up u, forward f) and the side normals of the picture's
        central FILL_TARGET and FILL_LIMIT fractions, from the (fixed) direction and field of view."""
        d = self.direction / np.linalg.norm(self.direction) if normalize else self.direction
        self.direction = d
        s, u, f = Camera(d, np.zeros(3), self.up, self.fov).basis()  # the same for every camera along d
        self.s, self.u, self.f = s, u, f
        tv = math.tan(math.radians(self.fov) / 2.0)
        th = tv * self.aspect
        self.tan = (th, tv)

        def normals(fill):
            a, b = fill * th, fill * tv
            return np.stack([s - a * f, -s - a * f, u - b * f, -u - b * f])

        self.n_target, self.n_limit = normals(FILL_TARGET), normals(FILL_LIMIT)

    def _support(self, pts: np.ndarray, pad, normals: np.ndarray):
        """(largest n_k . p + pad |n_k| over the points (4,), their nearest and farthest depth
        along the view axis, with the pads)."""
        pad = np.broadcast_to(np.asarray(pad, dtype=np.float64), (len(pts),))
        h = (pts @ normals.T + pad[:, None] * np.linalg.norm(normals, axis=1)).max(axis=0)
        z = pts @ self.f
        return h, float((z - pad).min()), float((z + pad).max())

    def need(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What this frame must show: points (k, 3) m and their pads (k,): the visible masses and
        the corners of the patch of ground around those that reach it (but those resting on it
        since the first frame)."""
        p = x[self.visible]
        pts, pads = [p], [self.pad]
        if self.ground is not None and self.margin > 0:
            gh, gr = self.ground
            on = p[:, 2] - gh <= gr + 2.0 * self.pad
            self.resting = on if self.resting is None else self.resting & on
            near = on & ~self.resting
            if near.any():
                q = p[near]
                x0, x1 = q[:, 0].min() - self.margin, q[:, 0].max() + self.margin
                y0, y1 = q[:, 1].min() - self.margin, q[:, 1].max() + self.margin
                pts.append(np.array([[x0, y0, gh], [x1, y0, gh], [x1, y1, gh], [x0, y1, gh]]))
                pads.append(np.zeros(4))
        return np.concatenate(pts), np.concatenate(pads)

    def ahead(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(k, 3) m: where the moving masses (``movers``) at ``x`` with velocities ``v`` will be
        :attr:`horizon` s later in a ballistic flight (and the top of an upward one), stopped where
        they reach the ground, at most AHEAD_MAX x the first frame's size from where they are."""
        m = self.movers
        if not m.any() or v is None or self.horizon <= 0:
            return np.zeros((0, 3))
        p, w = x[m], np.asarray(v, dtype=np.float64)[m]
        g = self.gravity
        t = np.full(len(p), self.horizon)
        gz = float(g[2])
        if self.ground is not None and gz < 0:
            gh, gr = self.ground
            h = np.maximum(p[:, 2] - (gh + gr[m[self.visible]]), 0.0)  # above the touching height
            t = np.minimum(t, (w[:, 2] + np.sqrt(w[:, 2] ** 2 + 2.0 * -gz * h)) / -gz)
        ends = [t]
        if gz < 0:
            ends.append(np.clip(w[:, 2] / -gz, 0.0, t))  # an upward flight's top
        out = []
        for tt in ends:
            q = p + w * tt[:, None] + 0.5 * g * (tt ** 2)[:, None]
            d = q - p
            n = np.linalg.norm(d, axis=1)
            cap = AHEAD_MAX * self.size0
            far = n > cap
            q[far] = p[far] + d[far] * (cap / n[far])[:, None]
            out.append(q)
        out = np.concatenate(out)
        return out[np.all(np.isfinite(out), axis=1)]

    def _grow(self, pts, pad) -> None:
        """Take ``pts`` (with their pads) into the envelope."""
        if not len(pts):
            return
        h, zlo, zhi = self._support(pts, pad, self.n_target)
        if self.h is None:
            self.h, self.zlo, self.zhi = h, zlo, zhi
        else:
            self.h, self.zlo, self.zhi = np.maximum(self.h, h), min(self.zlo, zlo), max(self.zhi, zhi)

    def goal(self) -> np.ndarray:
        """The position (m) of the closest camera holding the envelope in FILL_TARGET of the
        picture, centred on it: with P = a s + b u + c f, the right and left sides need
        ``a - A c >= h0`` and ``-a - A c >= h1`` (A = FILL_TARGET tan of the half field of view),
        so ``c <= -(h0 + h1) / 2A`` and a = (h0 - h1) / 2 centres it; the same for up and down; c
        also keeps the camera CLEARANCE x the envelope's depth in front of its nearest point. With
        a fixed look-at point L, P = L + D d and D is the least distance meeting the four sides."""
        h = self.h
        th, tv = self.tan
        A, B = FILL_TARGET * th, FILL_TARGET * tv
        clear = CLEARANCE * max(self.zhi - self.zlo, 1e-6)
        if self.lookat is not None:
            L, d = self.lookat, self.direction
            dist = max(float(np.max((h - self.n_target @ L) / (self.n_target @ d))),
                       float(L @ self.f) - (self.zlo - clear))
            return L + max(dist, 1e-6) * d
        c = min(-(h[0] + h[1]) / (2.0 * A), -(h[2] + h[3]) / (2.0 * B), self.zlo - clear)
        return 0.5 * (h[0] - h[1]) * self.s + 0.5 * (h[2] - h[3]) * self.u + c * self.f

    def _camera(self, position: np.ndarray) -> Camera:
        """The Camera at ``position``: looking along the fixed direction at the fixed look-at point
        or at the envelope's middle depth."""
        look = self.lookat
        if look is None:
            look = position + max(0.5 * (self.zlo + self.zhi) - float(position @ self.f), 1e-6) * self.f
        return Camera(position, look, self.up, self.fov)

    # ------------------------------------------------------------------ per frame
    def update(self, x, v=None) -> Camera:
        """The camera of the next frame, whose positions (N, 3) m are ``x`` (and velocities ``v``,
        m/s, for the look-ahead)."""
        x = np.asarray(x, dtype=np.float64)
        self.frames += 1
        if self.fixed is None and self._fixed_at is not None:
            pos, look = self._fixed_at
            if look is None:  # a position without a look-at point: the first frame's centre
                p = x[self.visible]
                look = 0.5 * (p.min(0) + p.max(0))
            self.fixed = self.camera = Camera(pos, look, self.up, self.fov)
        if self.fixed is not None:
            return self.fixed
        if not np.all(np.isfinite(x[self.visible])):
            return self.camera  # (a run that blows up stops at this frame)
        first = self.h is None
        if first:
            p = x[self.visible]
            lo, hi = (p - self.pad[:, None]).min(0), (p + self.pad[:, None]).max(0)
            self.size0 = float(np.linalg.norm(hi - lo))
            self.margin = GROUND_MARGIN * self.size0
            if self.direction is None:  # from what the first frame shows
                pts = np.concatenate([x[self.visible], self.extras])
                self.direction = default_direction(pts.min(0), pts.max(0))
            self._set_axes()
            self._grow(self.extras, 0.0)
        pts, pads = self.need(x)
        self._grow(pts, pads)
        self._grow(self.ahead(x, v), 0.0)
        goal = self.goal()
        if first:
            self.position = goal
        else:
            # towards the goal by the smoothing step, or as far as this frame's masses need
            start, delta = self.position, goal - self.position
            hl, zlo, _ = self._support(pts, pads, self.n_limit)
            t = self.alpha
            slack = self.n_limit @ start - hl  # >= 0: that side holds them at start
            rate = self.n_limit @ delta
            for k in range(4):
                if slack[k] + t * rate[k] < 0 and rate[k] > 0:
                    t = max(t, -slack[k] / rate[k])
            ahead_of = zlo - float(start @ self.f)  # depth of the nearest mass
            fwd = float(delta @ self.f)
            eps = 1e-3 * max(self.zhi - self.zlo, 1e-6)
            if ahead_of - t * fwd < eps and fwd < 0:
                t = max(t, (eps - ahead_of) / -fwd)
            self.position = start + min(t, 1.0) * delta
        self.camera = self._camera(self.position)
        return self.camera

    # ------------------------------------------------------------------ checkpoints
    def get_state(self) -> dict | None:
        """Plain data from which :meth:`set_state` continues the rule exactly (None before the
        first frame or for a fixed camera)."""
        if self.fixed is not None or self.h is None:
            return None
        return {"h": self.h.tolist(), "zlo": self.zlo, "zhi": self.zhi, "position": self.position.tolist(),
                "direction": self.direction.tolist(), "margin": self.margin, "size0": self.size0,
                "frames": self.frames,
                "resting": None if self.resting is None else np.nonzero(self.resting)[0].tolist()}

    def set_state(self, state: dict | None) -> None:
        if state is None:
            return
        self.direction = np.asarray(state["direction"], np.float64)
        self._set_axes(normalize=False)  # (stored unit: normalizing again could change its last bits)
        self.h = np.asarray(state["h"], np.float64)
        self.zlo, self.zhi = float(state["zlo"]), float(state["zhi"])
        self.position = np.asarray(state["position"], np.float64)
        self.margin, self.size0 = float(state["margin"]), float(state["size0"])
        self.frames = int(state["frames"])
        if state.get("resting") is not None:
            self.resting = np.zeros(int(self.visible.sum()), dtype=bool)
            self.resting[np.asarray(state["resting"], dtype=np.int64)] = True
        self.camera = self._camera(self.position)


def drawn_radius_bound(builder, n: int, rest_lengths=None) -> np.ndarray:
    """(N,) m: at least the radius the renderer draws each mass with by default (its contact
    radius with collisions, else 0.6 x the median atom link rest length: the renderer's
    0.15 x that length, up to 4x for heavy masses)."""
    c = getattr(builder, "collisions", None)
    if c is not None:
        return np.asarray(builder.radii(float(c.radius)), dtype=np.float64).reshape(n)
    rest = np.asarray(rest_lengths if rest_lengths is not None else [], dtype=np.float64)
    ref = float(np.median(rest)) if len(rest) else 0.01
    return np.full(n, 0.6 * ref)


def scene_framing(sim, width: int, height: int, spec=None, playback_fps: float = 25.0, x0=None,
                  fps: float | None = None) -> Framing:
    """The :class:`Framing` of a finalized scene ``sim`` (a :class:`tcement.Simulation`): its
    visible masses (all but the builder's hidden ones and the ground's), their drawn radii, the
    ground, the pendulum bob's swing and the ceiling slabs; the look-ahead follows the mobile
    masses of the objects (not the pendulum: its swing is framed whole)."""
    from .. import links as L
    from .camera import swing_points
    from .ceiling import box_corners, slab_boxes

    b = sim.builder
    n = int(sim.mass_count)
    x0 = sim.positions() if x0 is None else np.asarray(x0, dtype=np.float64)
    hidden = np.ones(n, dtype=bool)
    hidden[sim.visible_masses()] = False  # the builder's hidden masses (the ground's among them)
    g = getattr(b, "ground", None)
    table = sim.model.links
    rest = table.rest[table.type != L.CEMENT] if table.count else None
    pad = drawn_radius_bound(b, n, rest)
    ground = None
    if g is not None:
        c = getattr(b, "collisions", None)
        gr = float(g.radius) if g.radius is not None else (pad if c is not None else 0.0)
        ground = (float(g.height), gr)
    extras = [np.zeros((0, 3))]
    if getattr(b, "pendulum", None) is not None:
        pivot, bob = (int(i) for i in b.pendulum)
        release = getattr(getattr(sim, "scene", None), "bob_release", None)
        start = x0[bob] if release is None else np.asarray(release, dtype=np.float64).reshape(3)
        arc = np.concatenate([swing_points(x0[pivot], start), x0[bob][None, :]])
        for e in np.concatenate([np.eye(3), -np.eye(3)]):  # the bob's drawn sphere along its path
            extras.append(arc + pad[bob] * e)
    for lo, hi in slab_boxes(b, x0):
        extras.append(box_corners(lo, hi))
    atom = np.asarray(sim.model.np["atom"], dtype=np.int64)
    env = np.isin(atom, np.fromiter(getattr(b, "environment_atoms", ()) or (), dtype=np.int64))
    movers = ~hidden & ~np.asarray(sim.model.np["fixed"], dtype=bool) & ~env
    return Framing(~hidden, pad, width, height, spec=spec, ground=ground, extras=np.concatenate(extras),
                   playback_fps=playback_fps, fps=fps, movers=movers, gravity=getattr(b, "gravity", (0, 0, -9.81)))
