"""What one frame of a scene draws, without the window: :class:`SceneDrawing`.

A drawing reads a finalized scene (a :class:`tcement.Simulation`, or a :class:`tcement.model.Model`
with its positions) and never steps physics. It holds GGUI vertex fields (allocated once) that
:meth:`SceneDrawing.update` refills from numpy every frame, and :meth:`SceneDrawing.draw` draws them
into any GGUI canvas and scene: the hidden window of the offscreen :class:`~tcement.render.Renderer`
or the visible one of the viewer (:mod:`tcement.view`). It draws

* masses as spheres (hidden masses such as the invisible ceiling and the ground mass left out),
* atom links as thin lines in a darker shade of their atom's colour,
* cement links as thicker lines coloured by zone (1 blue, 2 green to yellow near d_break,
  3 red); a broken link is not drawn (both ends of its line are moved behind the camera, since
  GGUI ignores ``vertex_count``),
* in the "solid" style, each atom as a flat-shaded surface deforming with its masses,
* the ground as a checkerboard plane at the ground height (projected with the camera maths
  of :mod:`.camera` and drawn in 2D under the 3D scene: a lit full-screen GGUI mesh costs
  ~75 ms per light per frame on lavapipe), its tiles sized by the scene, not by the camera, so
  they keep their size while a moving camera widens,
* each hidden support (the columns' invisible ceiling block) as a faint slab (:mod:`.ceiling`),

over a vertical background gradient. Colour modes (``color_by``, :data:`COLOR_MODES`) are described
in :class:`SceneDrawing`. Found here: every point light costs a full fragment-shading pass on
lavapipe (GGUI always adds one black light, so one key light plus ambient is used).
"""

from __future__ import annotations

import numpy as np
import taichi as ti

from .. import links as L
from .. import runtime
from ..config.schema import COLOR_MODES  # the colour modes, described in SceneDrawing
from . import colors as C
from .camera import Camera, camera_from, project, swing_points
from .ceiling import box_corners, slab_boxes, slab_mesh
from .geometry import GROUND_CELLS, atom_surface, ground_screen_triangles, nice_step
from .vbo import VertexBuffer

STYLES = ("lines", "solid")
#: Atom-link strain (relative change of length since the drawing was built) drawn at full colour
#: in the "stretch" mode; cement links saturate at their break strain.
STRETCH_ATOM_FULL = 0.02
#: Largest number of 2D vertices a drawing whose camera moves may need: the background's 6 and up
#: to 3 triangles for each ground tile clipped at the near plane, with at most 2 GROUND_CELLS tiles
#: each way from the centre (SceneDrawing._tile makes the tiles larger beyond that). Allocated once:
#: GGUI keeps per-field resources, so a drawing never swaps its fields for larger ones mid-run.
MAX_2D_VERTICES = 6 + 9 * (4 * GROUND_CELLS) ** 2

def check_color_by(mode: str) -> None:
    """ValueError unless ``mode`` is one of :data:`COLOR_MODES`."""
    if mode not in COLOR_MODES:
        raise ValueError(f"color_by must be one of {', '.join(repr(m) for m in COLOR_MODES)}, got {mode!r}")


def check_picture(width, height, style: str, color_by: str) -> None:
    """ValueError unless width and height are pixel counts in 16..8192 and style and color_by are
    known (:data:`STYLES`, :data:`COLOR_MODES`)."""
    if style not in STYLES:
        raise ValueError(f"style must be one of {STYLES}, got {style!r}")
    check_color_by(color_by)
    for v, nm in ((width, "width"), (height, "height")):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= 8192:
            raise ValueError(f"{nm} must be an integer number of pixels in 16..8192, got {v!r}")


def _model_of(source):
    return source.model if hasattr(source, "model") and hasattr(source.model, "links") else source


def _read_positions(source) -> np.ndarray:
    return np.asarray(source.positions(), dtype=np.float64)


def _read_link_states(source, nl: int) -> np.ndarray:
    if hasattr(source, "link_states"):
        return np.asarray(source.link_states())[:nl]
    state = getattr(source, "state", source)
    if hasattr(state, "link_state"):
        return state.link_state.to_numpy()[:nl]
    return np.zeros(nl, dtype=np.int32)


def _read_damages(source, nl: int) -> np.ndarray:
    """Fatigue damage of every link (zeros when the source has none)."""
    if hasattr(source, "damages"):
        return np.asarray(source.damages(), dtype=np.float64)[:nl]
    state = getattr(source, "state", source)
    if hasattr(state, "damages"):
        return np.asarray(state.damages(nl), dtype=np.float64)
    return np.zeros(nl)


def _index_list(value, n: int) -> np.ndarray:
    if value is None:
        return np.zeros(0, dtype=np.int64)
    if isinstance(value, (list, tuple)):
        parts = [np.asarray(v, dtype=np.int64).reshape(-1) for v in value]
        arr = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
    else:
        arr = np.asarray(value, dtype=np.int64).reshape(-1)
    return arr[(arr >= 0) & (arr < n)]


def _ground_height(builder):
    g = getattr(builder, "ground", None) if builder is not None else None
    if g is None:
        return None
    for nm in ("height", "z", "level"):
        h = getattr(g, nm, None)
        if h is not None:
            try:
                return float(h)
            except (TypeError, ValueError):
                continue
    return 0.0


def _contact_radii(builder, n: int) -> np.ndarray:
    """Contact (buffer) radius per mass, m: the builder's per-mass radii with the collisions'
    default; zeros without collisions."""
    c = getattr(builder, "collisions", None) if builder is not None else None
    default = float(getattr(c, "radius", 0.0) or 0.0) if c is not None else 0.0
    fn = getattr(builder, "radii", None)
    if callable(fn):
        try:
            r = np.asarray(fn(default), dtype=np.float64).reshape(-1)
            if r.shape == (n,) and np.all(np.isfinite(r)):
                return np.maximum(r, 0.0) if c is not None else np.zeros(n)
        except (TypeError, ValueError):
            pass
    return np.full(n, default)


def _ground_mass(builder):
    g = getattr(builder, "ground", None) if builder is not None else None
    for nm in ("mass_id", "mass_index", "index"):
        v = getattr(g, nm, None)
        if v is not None:
            try:
                return int(v)
            except (TypeError, ValueError):
                pass
    return None



class SceneDrawing:
    """The frame of one scene as GGUI vertex fields, drawn into a given canvas and scene.

    sim: a :class:`tcement.Simulation` (or a :class:`tcement.model.Model`, then give
    ``positions``). width, height: pixels of the picture it is drawn into. style: "lines" (masses
    and links, the paper's style) or "solid" (atoms as shaded surfaces, cement lines between them).
    camera: None (automatic 3/4 view framing the visible masses as built and the pendulum bob's
    swing, not the ground; z up), a :class:`Camera`, or a dict / object with ``position``,
    ``lookat``, ``direction`` (towards the camera, for an automatic distance), ``up``, ``fov``
    (degrees, vertical; metres). movable_camera: the camera will change (:meth:`set_camera`), so
    the ground's screen triangles get room for any view.

    Options: radius (m, scalar or per mass; default: ``radius_scale`` x each mass's buffer
    (contact) radius when the scene has collisions (a mobile mass that is an atom of its own,
    such as the pendulum bob, at its full contact radius), else 0.15 x the median atom link rest
    length, heavy mobile masses such as a pendulum bob drawn larger by the cube root of their
    mass ratio, up to 4x); mass_colors (N, 3) in [0, 1]; fragment_of_atom (mapping or array: atom id
    -> fragment id, colours from :data:`colors.PALETTE`); default colours by atom id.
    ground_height (m) places the ground plane (default: the builder's ground, drawn where the
    drawn spheres of resting masses touch it, i.e. raised by the median of ground contact
    radius minus drawn radius; without a ground, under the lowest mass); show_ground; hidden: extra mass indices
    not to draw; background: "gradient" or an RGB triple; builder: where hidden masses, atom
    names and the ground are read (default ``sim.builder``); show_ceiling: draw the hidden
    supports (an invisible ceiling) as faint slabs.

    color_by (one of :data:`COLOR_MODES`; may be changed between frames):

    * "atom" (default): each atom its palette colour, cement links by zone;
    * "fragment": every frame, ``sim.fragments()`` colours each fragment after its lowest atom id,
      so a piece that breaks off changes colour while the rest keeps its own;
    * "cement_zone": each mass takes the zone colour of its most stretched intact cement link
      (light grey without one), so the solid style shows where the cement is loaded;
    * "speed": masses by speed on a dark-to-yellow scale, the square root of the speed over
      :attr:`speed_full` (m/s; default the speed of a fall from the height of the scene as built,
      sqrt(2 g h), at least 0.1 m/s), so slow motion stays visible;
    * "stretch": links by their strain since the drawing was built (blue shorter, red longer;
      signed square root, full at :data:`STRETCH_ATOM_FULL` for atom links and at the break
      strain for cement links), masses by the mean strain of their atom links;
    * "damage": cement links by their fatigue damage (grey 0, yellow, orange, red 1; see
      :mod:`tcement.fatigue`), masses by the largest damage of their intact cement links (grey
      without one), so the worn joints show before they break.
    """

    def __init__(self, sim, width: int = 1280, height: int = 720, style: str = "lines", camera=None, *,
                 radius=None, mass_colors=None, fragment_of_atom=None, ground_height=None,
                 show_ground: bool = True, hidden=None, background="gradient", builder=None,
                 positions=None, line_width: float | None = None, radius_scale: float = 0.3,
                 color_by: str = "atom", movable_camera: bool = False, show_ceiling: bool = True):
        check_picture(width, height, style, color_by)
        self.color_by = color_by
        if runtime.current() is None:
            raise RuntimeError("Taichi is not initialised: build the simulation (finalize) before drawing it")
        self.width, self.height, self.style = int(width), int(height), style
        self.movable_camera = bool(movable_camera)
        self._generation = runtime.generation()
        model = _model_of(sim)
        self.model = model
        self._source = sim
        self.builder = builder if builder is not None else getattr(sim, "builder", None)
        n = int(model.n)
        self.n = n
        table = model.links
        self.nl = int(table.count)
        atom = np.asarray(model.np["atom"], dtype=np.int64)
        fixed = np.asarray(model.np["fixed"], dtype=bool)
        mass = np.asarray(model.np["mass"], dtype=np.float64)
        self._atom = atom
        self._fixed = fixed

        # ------------------------------------------------------------ what is visible
        hide = np.zeros(n, dtype=bool)
        hide[_index_list(getattr(self.builder, "hidden_masses", None), n)] = True
        hide[_index_list(hidden, n)] = True
        gm = _ground_mass(self.builder)
        if gm is not None and 0 <= gm < n:
            hide[gm] = True
        self.hidden = hide
        x0 = _read_positions(sim) if positions is None else np.asarray(positions, dtype=np.float64)
        if x0.shape != (n, 3):
            raise ValueError(f"positions must have shape ({n}, 3), got {x0.shape}")
        self._x0 = x0
        rest_x = x0
        if self.builder is not None and hasattr(self.builder, "positions"):
            bx = np.asarray(self.builder.positions(), dtype=np.float64)
            if bx.shape == (n, 3):
                rest_x = bx
        vis = np.nonzero(~hide)[0]
        if not len(vis):
            vis = np.arange(n)
        pairs = table.pairs.astype(np.int64) if self.nl else np.zeros((0, 2), np.int64)
        types = table.type if self.nl else np.zeros(0, np.int32)
        link_vis = ~(hide[pairs[:, 0]] | hide[pairs[:, 1]]) if self.nl else np.zeros(0, bool)
        is_cement = types == L.CEMENT

        # ------------------------------------------------------------ sizes
        if self.nl:
            atom_links = ~is_cement
            base = table.rest[atom_links] if np.any(atom_links) else table.rest
            ref = float(np.median(base)) if len(base) else 0.0
        else:
            ref = 0.0
        lo, hi = x0[vis].min(axis=0), x0[vis].max(axis=0)
        if ref <= 0:
            ref = 0.05 * max(float(np.linalg.norm(hi - lo)), 1e-3)
        if not (isinstance(radius_scale, (int, float)) and np.isfinite(radius_scale) and radius_scale > 0):
            raise ValueError(f"radius_scale must be a number > 0, got {radius_scale!r}")
        contact = _contact_radii(self.builder, n)
        if radius is None:
            if np.any(contact > 0):
                # sized by the buffer (contact) radius, scaled down so links stay visible;
                # a mobile mass alone in its atom (a pendulum bob) is drawn at its full size
                r = np.where(contact > 0, radius_scale * contact, radius_scale * 0.5 * ref)
                count = np.bincount(atom)[atom]
                single = (count == 1) & ~fixed & (contact > 0)
                r = np.where(single, contact, r)
            else:
                r = np.full(n, 0.15 * ref)
                mob = ~fixed
                if np.any(mob):
                    m_med = float(np.median(mass[mob]))
                    scale = np.clip(np.cbrt(mass / m_med), 1.0, 4.0)
                    r = np.where(mob, r * scale, r)
        else:
            r = np.asarray(radius, dtype=np.float64)
            r = np.full(n, float(r)) if r.ndim == 0 else r.reshape(-1)
            if r.shape != (n,) or not np.all(np.isfinite(r)) or np.any(r < 0):
                raise ValueError(f"radius must be a finite scalar or ({n},) array of metres >= 0")
        self.radius = r

        # ------------------------------------------------------------ ground and camera
        gh = ground_height
        if gh is None:
            gh = _ground_height(self.builder)
            if gh is not None:
                # Masses rest on the ground at height + their ground contact radius; draw the
                # plane where the drawn spheres then touch it, so resting objects do not hover.
                g = self.builder.ground
                g_r = contact if getattr(g, "radius", None) is None else np.full(n, float(g.radius))
                mob_vis = ~hide & ~fixed
                if np.any(mob_vis):
                    gh += float(np.median(g_r[mob_vis] - r[mob_vis]))
        self.show_ground = bool(show_ground)
        if gh is None:
            gh = float((x0[vis, 2] - r[vis]).min())
        self.ground_height = float(gh)
        # ground tiles: about 0.4 x the size of the scene as built (a 1-2-5 size; the same for a run
        # resumed mid-way)
        self._tile0 = nice_step(0.4 * max(float(np.linalg.norm(np.ptp(rest_x[vis], axis=0))), 1e-3))
        # The automatic camera frames the objects as built (the same camera when a run is resumed
        # mid-way) and the path of the pendulum's bob; not the ground (the picture shows it behind),
        # nor the pivot (its rod may leave the picture at the top).
        env = np.isin(atom, np.fromiter(getattr(self.builder, "environment_atoms", ()) or (), dtype=np.int64))
        objects = np.nonzero(~hide & ~env)[0]
        slabs = slab_boxes(self.builder, x0) if show_ceiling else []
        self._slabs = slab_mesh(self.builder if show_ceiling else None, x0)
        frame_pts = np.concatenate([rest_x[objects if len(objects) else vis], self._swing(rest_x, sim)]
                                   + [box_corners(a, b) for a, b in slabs])
        pad = float(r[vis].max())
        lo_b, hi_b = frame_pts.min(axis=0) - pad, frame_pts.max(axis=0) + pad
        self.camera: Camera = camera_from(camera, lo_b, hi_b, self.width / self.height, points=frame_pts, pad=pad)
        self._hide_point = self._behind(self.camera)

        # ------------------------------------------------------------ colours
        self._fixed_atom = self._atoms_all_fixed(atom, fixed)
        self._default_colors = self._colors_for(mass_colors, fragment_of_atom)

        # ------------------------------------------------------------ what to draw, per style
        surf_atoms = {}
        if style == "solid":
            names = getattr(self.builder, "atom_names", {}) or {}
            order = np.argsort(atom, kind="stable")
            bounds = np.nonzero(np.diff(atom[order]))[0] + 1
            for idx in np.split(order, bounds):
                if len(idx) < 3 or np.any(hide[idx]):
                    continue
                got = atom_surface(rest_x[idx], names.get(int(atom[idx[0]]), ""))
                if got is not None:
                    surf_atoms[int(atom[idx[0]])] = idx[got[0]]
        self._surface_tris = (np.concatenate(list(surf_atoms.values())) if surf_atoms
                              else np.zeros((0, 3), np.int64))
        in_surface = np.zeros(n, dtype=bool)
        if surf_atoms:
            in_surface[np.unique(self._surface_tris)] = True
            for a in surf_atoms:
                in_surface[atom == a] = True
        self._sphere_idx = np.nonzero(~hide & ~in_surface)[0]
        same_surf_atom = (in_surface[pairs[:, 0]] & in_surface[pairs[:, 1]]
                          & (atom[pairs[:, 0]] == atom[pairs[:, 1]])) if self.nl else np.zeros(0, bool)
        self._atom_links = np.nonzero(link_vis & ~is_cement & ~same_surf_atom)[0]
        self._cement_links = np.nonzero(link_vis & is_cement)[0]
        self._pairs = pairs
        if len(self._cement_links):
            cl = self._cement_links
            self._c_rest = table.rest[cl]
            self._c_break = table.dbreak[cl]
            self._c_free = table.dfree[cl]
        scale = self.height / 720.0
        lw = 1.5 if line_width is None else float(line_width)
        self._w_atom = max(1.0, round(lw * scale, 1))
        self._w_cement = max(2.0, round(2.2 * lw * scale, 1))
        if isinstance(background, str):
            if background != "gradient":
                raise ValueError(f"background must be 'gradient' or an RGB triple, got {background!r}")
            self._bg = None
        else:
            bg = np.asarray(background, dtype=np.float64).reshape(3)
            if np.any(bg < 0) or np.any(bg > 1):
                raise ValueError(f"background colour must be in [0, 1], got {background!r}")
            self._bg = tuple(float(v) for v in bg)

        self._rest_x = rest_x
        self._init_color_modes(table, pairs, is_cement, rest_x, vis)
        self._ti_camera = ti.ui.Camera()
        self._alloc_fields()

    # ------------------------------------------------------------------ set-up helpers
    def _swing(self, rest_x, sim) -> np.ndarray:
        """(k, 3) points (m) of the pendulum bob's swing from its release point (none without a
        pendulum): the release point is the scene's (``sim.scene.bob_release``) when known."""
        pend = getattr(self.builder, "pendulum", None)
        if pend is None:
            return np.zeros((0, 3))
        pivot, bob = (int(i) for i in pend)
        if not (0 <= pivot < self.n and 0 <= bob < self.n):
            return np.zeros((0, 3))
        release = getattr(getattr(sim, "scene", None), "bob_release", None)
        start = rest_x[bob] if release is None else np.asarray(release, dtype=np.float64).reshape(3)
        return swing_points(rest_x[pivot], start)

    @staticmethod
    def _atoms_all_fixed(atom, fixed) -> np.ndarray:
        if not len(atom):
            return np.zeros(0, dtype=bool)
        na = int(atom.max()) + 1
        mobile = np.bincount(atom, weights=(~fixed).astype(np.float64), minlength=na)
        return mobile[atom] == 0  # per mass: its atom has no mobile mass

    def _colors_for(self, mass_colors, fragment_of_atom, fragments=None) -> np.ndarray:
        n = self.n
        if fragments is not None and mass_colors is None and fragment_of_atom is None:
            fragment_of_atom = {int(a): int(min(f)) for f in fragments if len(f) for a in f}
        if mass_colors is not None:
            c = np.asarray(mass_colors, dtype=np.float64)
            if c.shape != (n, 3) or not np.all(np.isfinite(c)):
                raise ValueError(f"mass_colors must be an ({n}, 3) array of RGB in [0, 1]")
            return np.clip(c, 0.0, 1.0)
        if fragment_of_atom is not None:
            if isinstance(fragment_of_atom, dict):
                na = int(self._atom.max()) + 1
                lut = np.arange(na, dtype=np.int64)
                for a, f in fragment_of_atom.items():
                    if 0 <= int(a) < na:
                        lut[int(a)] = int(f)
                frag = lut[self._atom]
            else:
                fa = np.asarray(fragment_of_atom, dtype=np.int64).reshape(-1)
                if fa.size <= int(self._atom.max()):
                    raise ValueError(f"fragment_of_atom must have an entry for every atom id "
                                     f"(0..{int(self._atom.max())}), got {fa.size}")
                frag = fa[self._atom]
            c = C.palette_colors(frag)
        else:
            c = C.palette_colors(self._atom)
        return np.where(self._fixed_atom[:, None], C.FIXED_COLOR, c)

    def _init_color_modes(self, table, pairs, is_cement, rest_x, vis) -> None:
        """Reference data of the "speed", "stretch" and "cement_zone" colour modes."""
        x0 = self._x0
        grav = getattr(self.builder, "gravity", None)
        g = float(np.linalg.norm(np.asarray(grav, dtype=np.float64))) if grav is not None else 0.0
        h = float(np.ptp(x0[vis, 2])) if len(vis) else 0.0
        self.speed_full = max(float(np.sqrt(2.0 * g * h)), 0.1)
        al = self._atom_links
        if len(al):
            p = pairs[al]
            self._al_len0 = np.maximum(np.linalg.norm(x0[p[:, 0]] - x0[p[:, 1]], axis=1), 1e-30)
            ends = p.reshape(-1)
            self._al_ends = ends
            self._al_count = np.maximum(np.bincount(ends, minlength=self.n), 1)
        cl = self._cement_links
        if len(cl):
            self._c_full = np.maximum(self._c_break / np.maximum(self._c_rest, 1e-30) - 1.0, 1e-6)

    @property
    def color_by(self) -> str:
        return self._color_by

    @color_by.setter
    def color_by(self, mode: str) -> None:
        check_color_by(mode)
        self._color_by = mode

    def legend(self) -> str:
        """One line saying what the colours of the current mode mean."""
        return {"atom": "atom colours; cement: zone 1 blue, 2 green, 3 red",
                "fragment": "fragment colours; cement: zone 1 blue, 2 green, 3 red",
                "cement_zone": "zone of the most stretched cement link",
                "speed": f"speed: dark 0 to yellow {self.speed_full:.3g} m/s (sqrt scale)",
                "stretch": f"strain: blue shorter, red longer (full {100 * STRETCH_ATOM_FULL:g} %)",
                "damage": "fatigue damage: grey 0, yellow, orange, red 1 (worn out)"}[self._color_by]

    def _alloc_fields(self) -> None:
        """GGUI vertex buffers in its own layout, made once and refilled from numpy every frame,
        drawn through GGUI's entry points (:mod:`.vbo`: ti.ui's calls with Taichi fields lost
        meshes in some frames; these also spare its copy kernels)."""
        self._uploaded_colors = None
        ns, na, nc = len(self._sphere_idx), len(self._atom_links), len(self._cement_links)
        nt = len(self._surface_tris)
        self._closed = False
        self._sph = VertexBuffer(ns)
        self._sph.set(radii=self.radius[self._sphere_idx])
        self._al, self._cl = VertexBuffer(2 * na), VertexBuffer(2 * nc)
        # one mesh: the atoms' surfaces, then the ceiling slabs (buffers kept by the drawing: vbo.py)
        self._mesh = VertexBuffer(3 * nt + len(self._slabs[0]))
        self._mesh.set(*self._slabs, start=3 * nt)
        v2, c2 = self._screen_2d()
        self._n_2d = len(v2)
        self._cap_2d = max(MAX_2D_VERTICES, self._n_2d) if self.movable_camera else self._n_2d
        self._layer_2d = VertexBuffer(self._cap_2d)
        if self._n_2d:
            self._upload_2d(v2, c2)

    def _screen_2d(self):
        """Background gradient and ground as screen-space triangles for the current camera:
        (vertices (k, 2), colours (k, 3)), float32."""
        f4 = np.float32
        verts2, cols2 = [], []
        if self._bg is None:
            bot, top = C.BACKGROUND_BOTTOM, C.BACKGROUND_TOP
            verts2.append(np.array([[0, 0], [1, 0], [1, 1], [0, 0], [1, 1], [0, 1]], f4))
            cols2.append(np.array([bot, bot, top, bot, top, top], f4))
        if self.show_ground:
            bg = (C.BACKGROUND_BOTTOM, C.BACKGROUND_TOP) if self._bg is None else (self._bg, self._bg)
            half = self._ground_half()
            gv, gc = ground_screen_triangles(self.camera, self.width, self.height, self._ground_center(), half,
                                             self.ground_height, background=bg, step=self._tile(half))
            verts2.append(gv)
            cols2.append(gc)
        v2 = np.concatenate(verts2) if verts2 else np.zeros((0, 2), f4)
        c2 = np.concatenate(cols2) if cols2 else np.zeros((0, 3), f4)
        return v2.astype(f4), c2.astype(f4)

    def _upload_2d(self, v2, c2) -> None:
        """Fill the 2D layer's buffer; the room left over (a movable camera's) holds degenerate
        triangles at the origin, which cover no pixel."""
        self._layer_2d.set(positions=v2, colors=c2)
        self._layer_2d.clear(len(v2))

    def _ground_center(self):
        vis = ~self.hidden
        x = self._rest_x  # as built: the same ground for a run resumed mid-way
        if not np.any(vis):
            return np.zeros(2)
        return 0.5 * (x[vis, :2].min(0) + x[vis, :2].max(0))

    def _ground_half(self) -> float:
        cam = self.camera
        c = cam.lookat
        return float(max(3.0 * np.linalg.norm(cam.position[:2] - c[:2]), cam.distance, 1e-3))

    def _tile(self, half: float) -> float:
        """Side (m) of the ground's tiles for a ground of half-width ``half``: the scene's tile, made
        2, 4, ... times larger only when there would be more than 2 GROUND_CELLS tiles per half-width."""
        step = self._tile0
        while half / step > 2 * GROUND_CELLS:
            step *= 2.0
        return step

    @staticmethod
    def _behind(camera: Camera) -> np.ndarray:
        """Where the lines of broken links are collapsed: a point behind the camera."""
        s, u, f = camera.basis()
        return (camera.position - f * camera.distance).astype(np.float32)

    def set_camera(self, camera: Camera) -> None:
        """Draw from ``camera`` from now on (the ground's screen triangles follow it). A drawing
        not built with ``movable_camera`` takes a new camera only when the ground then needs no
        more triangles than it had."""
        if not isinstance(camera, Camera):
            raise TypeError(f"set_camera needs a tcement.render.Camera, got {type(camera).__name__}")
        self._check_alive()
        old = self.camera
        self.camera = camera
        v2, c2 = self._screen_2d()
        if len(v2) > self._cap_2d:
            self.camera = old
            raise ValueError(f"this camera needs {len(v2)} ground vertices, the drawing has room for "
                             f"{self._cap_2d}: build it with movable_camera=True")
        self._hide_point = self._behind(camera)
        self._n_2d = len(v2)
        if self._cap_2d:
            self._upload_2d(v2, c2)

    # ------------------------------------------------------------------ colour modes, per frame
    def _mode_colors(self, src, x, ls):
        """(mass colours (n, 3), atom-link colours (l, 3) or None, cement colours (c, 3) or None)
        of the "cement_zone", "speed", "stretch" and "damage" modes."""
        n = self.n
        mode = self._color_by
        neutral = np.broadcast_to(C.NEUTRAL_COLOR, (n, 3))
        if mode == "speed":
            v = np.asarray(src.velocities(), dtype=np.float64) if hasattr(src, "velocities") else np.zeros((n, 3))
            sp = np.linalg.norm(v, axis=1)
            sp[self._fixed] = 0.0
            return C.speed_colors(np.sqrt(np.clip(sp / self.speed_full, 0.0, 1.0))), None, None
        if mode == "damage":
            cols = np.array(neutral)
            cl = self._cement_links
            if not len(cl):
                return cols, None, None
            dmg = _read_damages(src, self.nl)[cl]
            intact = np.nonzero(ls[cl] == 0)[0]
            if len(intact):
                p = self._pairs[cl[intact]]
                worst = np.zeros(n)
                np.maximum.at(worst, p[:, 0], dmg[intact])
                np.maximum.at(worst, p[:, 1], dmg[intact])
                has = np.zeros(n, bool)
                has[p.reshape(-1)] = True
                cols[has] = C.damage_colors(worst[has])
            return cols, None, C.damage_colors(dmg)
        if mode == "cement_zone":
            cols = np.array(neutral)
            cl = self._cement_links
            if len(cl):
                p = self._pairs[cl]
                d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
                span = np.maximum(self._c_break - self._c_rest, 1e-30)
                s = (d - self._c_rest) / span
                lc = C.cement_colors(d, self._c_rest, self._c_break, self._c_free)
                intact = np.nonzero(ls[cl] == 0)[0]
                if len(intact):
                    ends = np.concatenate([p[intact, 0], p[intact, 1]])
                    sk = np.concatenate([s[intact], s[intact]])
                    ck = np.concatenate([lc[intact], lc[intact]])
                    order = np.lexsort((sk, ends))  # by mass, then stretch: each mass's last is its most stretched
                    e_sorted = ends[order]
                    last = np.nonzero(np.append(e_sorted[1:] != e_sorted[:-1], True))[0]
                    cols[e_sorted[last]] = ck[order[last]]
            return cols, None, None
        # "stretch"
        cols = np.array(neutral)
        al_col = None
        al = self._atom_links
        if len(al):
            p = self._pairs[al]
            e = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1) / self._al_len0 - 1.0
            al_col = C.strain_colors(e / STRETCH_ATOM_FULL)
            mean = np.bincount(self._al_ends, weights=np.repeat(e, 2), minlength=n) / self._al_count
            has = np.bincount(self._al_ends, minlength=n) > 0
            cols[has] = C.strain_colors(mean[has] / STRETCH_ATOM_FULL)
        c_col = None
        cl = self._cement_links
        if len(cl):
            p = self._pairs[cl]
            e = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1) / np.maximum(self._c_rest, 1e-30) - 1.0
            c_col = C.strain_colors(e / self._c_full)
        return cols, al_col, c_col

    def _upload_colors(self, colors: np.ndarray, atom_link_colors=None) -> None:
        """Mass colours (and the atom links', by default a darker shade of their masses')."""
        same = (atom_link_colors is None and self._uploaded_colors is not None
                and np.array_equal(colors, self._uploaded_colors))
        if same:
            return
        col = colors.astype(np.float32)
        if len(self._sphere_idx):
            self._sph.set(colors=col[self._sphere_idx])
        if len(self._atom_links):
            if atom_link_colors is None:
                p = self._pairs[self._atom_links]
                self._al.set(colors=(0.55 * col[p]).reshape(-1, 3))
            else:
                self._al.set(colors=np.repeat(np.asarray(atom_link_colors, dtype=np.float32), 2, axis=0))
        if len(self._surface_tris):
            self._mesh.set(colors=col[self._surface_tris].reshape(-1, 3))
        self._uploaded_colors = colors.copy() if atom_link_colors is None else None

    def _check_alive(self) -> None:
        if getattr(self, "_closed", True):
            raise RuntimeError("this drawing is closed")
        if self._generation != runtime.generation():
            raise RuntimeError("Taichi was re-initialised after this drawing was built; build it again")

    # ------------------------------------------------------------------ per frame
    def update(self, sim=None, *, positions=None, link_states=None, mass_colors=None,
               fragment_of_atom=None, fragments=None) -> None:
        """Refill the vertex fields from ``sim`` (default: the one given at construction; a
        Simulation or a State). ``positions`` (N, 3) m and ``link_states`` (l,) override what is
        read from ``sim``; ``mass_colors`` / ``fragment_of_atom`` / ``fragments`` (lists of atom
        ids, as ``sim.fragments()``) recolour this frame."""
        self._check_alive()
        src = self._source if sim is None else sim
        x = _read_positions(src) if positions is None else np.asarray(positions, dtype=np.float64)
        if x.shape != (self.n, 3):
            raise ValueError(f"positions must have shape ({self.n}, 3), got {x.shape}")
        if link_states is None:
            ls = _read_link_states(src, self.nl) if self.nl else np.zeros(0, np.int32)
        else:
            ls = np.asarray(link_states).reshape(-1)
            if ls.shape != (self.nl,):
                raise ValueError(f"link_states must have shape ({self.nl},), got {ls.shape}")
        explicit = mass_colors is not None or fragment_of_atom is not None or fragments is not None
        atom_link_colors = cement_col = None
        if not explicit and self._color_by in ("cement_zone", "speed", "stretch", "damage"):
            colors, atom_link_colors, cement_col = self._mode_colors(src, x, ls)
        else:
            if fragments is None and self._color_by == "fragment" and not explicit and hasattr(src, "fragments"):
                fragments = src.fragments()
            if mass_colors is None and fragment_of_atom is None and fragments is None:
                colors = self._default_colors
            else:
                colors = self._colors_for(mass_colors, fragment_of_atom, fragments)
        self._upload_colors(colors, atom_link_colors)
        xf = x.astype(np.float32)
        hide_pt = self._hide_point
        if len(self._sphere_idx):
            self._sph.set(positions=xf[self._sphere_idx])
        if len(self._atom_links):
            p = self._pairs[self._atom_links]
            v = xf[p]  # (l, 2, 3)
            broken = ls[self._atom_links] != 0
            if np.any(broken):
                v[broken] = hide_pt
            self._al.set(positions=v.reshape(-1, 3))
        if len(self._cement_links):
            p = self._pairs[self._cement_links]
            v = xf[p]
            if cement_col is None:
                d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
                cement_col = C.cement_colors(d, self._c_rest, self._c_break, self._c_free)
            col = np.asarray(cement_col).astype(np.float32)
            broken = ls[self._cement_links] != 0
            v[broken] = hide_pt
            self._cl.set(positions=v.reshape(-1, 3), colors=np.repeat(col, 2, axis=0))
        if len(self._surface_tris):
            tv = xf[self._surface_tris]  # (t, 3, 3)
            nrm = np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])
            nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
            self._mesh.set(positions=tv.reshape(-1, 3), normals=np.repeat(nrm, 3, axis=0))

    def draw(self, canvas, scene) -> None:
        """Draw the fields as last updated into a GGUI ``canvas`` and its ``scene``."""
        self._check_alive()
        cam, tc = self.camera, self._ti_camera
        tc.position(*cam.position)
        tc.lookat(*cam.lookat)
        tc.up(*cam.up)
        tc.fov(cam.fov)
        tc.z_near(cam.near)
        tc.z_far(cam.far)
        canvas.set_background_color(tuple(C.BACKGROUND_TOP) if self._bg is None else self._bg)
        if self._n_2d:
            # Background gradient and ground, drawn in 2D under the 3D scene (the ground lies
            # below everything); a lit GGUI mesh covering the screen would cost ~75 ms per
            # light per frame on lavapipe.
            self._layer_2d.triangles(canvas)
        scene.set_camera(tc)
        s, u, f = cam.basis()
        dist = cam.distance
        key = cam.position + dist * (0.6 * s + 0.9 * u)
        # One light only: GGUI always adds a black one, and on lavapipe every light costs a
        # full pass of fragment shading.
        scene.ambient_light((0.40, 0.40, 0.42))
        scene.point_light(tuple(key), (0.78, 0.77, 0.74))
        self._mesh.mesh(scene, two_sided=True)
        self._sph.particles(scene, float(self.radius.mean()))
        self._al.lines(scene, self._w_atom)
        self._cl.lines(scene, self._w_cement)
        canvas.scene(scene)

    # ------------------------------------------------------------------ helpers
    def project(self, points):
        """Pixel coordinates (px, py, depth) of world points under this drawing's camera."""
        return project(points, self.camera, self.width, self.height)

    def visible_positions(self, sim=None) -> np.ndarray:
        """(k, 3) positions (m) of the masses this drawing shows, read from ``sim`` (default: its own)."""
        x = _read_positions(self._source if sim is None else sim)
        return x[~self.hidden]

    @property
    def closed(self) -> bool:
        return getattr(self, "_closed", True)

    def close(self) -> None:
        """Drop the vertex buffers (GGUI reads them only while drawing)."""
        self._closed = True
        self._sph = self._al = self._cl = self._mesh = self._layer_2d = None
