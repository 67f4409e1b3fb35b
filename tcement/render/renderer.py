"""Offscreen renderer: one Taichi GGUI frame per call, read back as an (H, W, 3) uint8 image.

The renderer reads a finalized scene (a :class:`tcement.Simulation`, or a
:class:`tcement.model.Model` with its positions) and never steps physics: each frame it reads
positions and link states as numpy, fills its own GGUI vertex fields (allocated once) and
draws

* masses as spheres (hidden masses such as the invisible ceiling and the ground mass left out),
* atom links as thin lines in a darker shade of their atom's colour,
* cement links as thicker lines coloured by zone (1 blue, 2 green to yellow near d_break,
  3 red); a broken link is not drawn (both ends of its line are moved behind the camera, since
  GGUI ignores ``vertex_count``),
* in the "solid" style, each atom as a flat-shaded surface deforming with its masses,
* the ground as a checkerboard plane at the ground height (projected with the camera maths
  of :mod:`.camera` and drawn in 2D under the 3D scene: a lit full-screen GGUI mesh costs
  ~75 ms per light per frame on lavapipe),

over a vertical background gradient. Rendering uses Vulkan (Mesa's lavapipe on CPU machines);
where it is missing, construction raises :class:`RenderUnavailable` with a one-line hint.

GGUI facts this relies on (taichi 1.7.4, see DESIGN.md section 8): ``show_window=False`` and no
``window.show()``; exactly one ``get_image_buffer_as_numpy()`` per frame; the buffer is
(W, H, 4) float32 with the origin at the bottom left. Found here: one window per process
(renderers of one size share it; see :class:`_SharedWindow`); Dear ImGui writes ``imgui.ini``
into the working directory when a window is destroyed (done from a scratch directory); every
point light costs a full fragment-shading pass on lavapipe (GGUI always adds one black light,
so one key light plus ambient is used).
"""

from __future__ import annotations

import atexit
import os
import tempfile
import time
import weakref

import numpy as np
import taichi as ti

from .. import links as L
from .. import runtime
from . import colors as C
from .camera import Camera, camera_from, project, swing_points
from .geometry import atom_surface, ground_screen_triangles
from .vulkan import INSTALL_HINT, RenderUnavailable, rendering_available

STYLES = ("lines", "solid")

_LIVE: "weakref.WeakSet[Renderer]" = weakref.WeakSet()


def _destroy_window(window) -> None:
    """Destroy a GGUI window from a scratch working directory: Dear ImGui writes its
    ``imgui.ini`` into the current directory when the window goes (at destroy, or at exit
    for a window never destroyed), and it must not litter the user's folder."""
    try:
        old = os.getcwd()
    except OSError:
        old = None
    with tempfile.TemporaryDirectory(prefix="tcement-ggui-") as scratch:
        os.chdir(scratch)
        try:
            window.destroy()
        finally:
            if old is not None:
                os.chdir(old)


class _SharedWindow:
    """The process's one GGUI window. GGUI cannot hold two: with two windows open, destroying
    either one crashes the process (segfault) at the next use of the other or at exit. So
    renderers of one size share a window (each frame is drawn and read back within one
    ``render`` call, so sharing is safe), and a renderer of another size must wait until the
    others are closed."""

    entry = None  # dict(window, canvas, scene, size, users)

    @classmethod
    def acquire(cls, size):
        e = cls.entry
        if e is not None:
            if e["size"] == size:
                e["users"] += 1
                return e
            raise RuntimeError(
                f"a Renderer of {e['size'][0]}x{e['size'][1]} pixels is open; GGUI allows one window per "
                f"process, so close() it before opening one of {size[0]}x{size[1]}")
        try:
            window = ti.ui.Window("tcement", size, show_window=False, vsync=False)
            canvas, scene = window.get_canvas(), window.get_scene()
        except Exception as err:  # GGUI raises RuntimeError("Vulkan must be available for GGUI") etc.
            raise RenderUnavailable(
                f"rendering disabled: GGUI could not open an offscreen window ({err}); {INSTALL_HINT}") from None
        cls.entry = {"window": window, "canvas": canvas, "scene": scene, "size": size, "users": 1}
        return cls.entry

    @classmethod
    def release(cls, e) -> None:
        if e is None or cls.entry is not e:
            return
        e["users"] -= 1
        if e["users"] <= 0:
            cls.entry = None
            _destroy_window(e["window"])


@atexit.register
def _close_all() -> None:  # before Taichi's own exit handlers (registered earlier, run later)
    for r in list(_LIVE):
        try:
            r.close()
        except Exception:
            pass
    if _SharedWindow.entry is not None:
        _SharedWindow.entry["users"] = 1
        _SharedWindow.release(_SharedWindow.entry)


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


class Renderer:
    """Offscreen renderer of one scene.

    sim: a :class:`tcement.Simulation` (or a :class:`tcement.model.Model`, then give
    ``positions``). width, height: pixels. style: "lines" (masses and links, the paper's style)
    or "solid" (atoms as shaded surfaces, cement lines between them). camera: None (automatic
    3/4 view framing the visible masses as built and the pendulum bob's swing, not the ground;
    z up), a :class:`Camera`, or a dict / object with ``position``, ``lookat``, ``direction``
    (towards the camera, for an automatic distance), ``up``, ``fov`` (degrees, vertical; metres).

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
    names and the ground are read (default ``sim.builder``). color_by: "atom" (default) or
    "fragment": every frame, ``sim.fragments()`` colours each fragment after its lowest atom id,
    so a piece that breaks off changes colour while the rest keeps its own.

    GGUI holds one window per process: renderers of the same size share it; opening one of
    another size while one is open raises RuntimeError. Close renderers (``close()`` or
    ``with``). The first frame of a renderer compiles GGUI's copy kernels (~1 s on CPU).
    """

    def __init__(self, sim, width: int = 1280, height: int = 720, style: str = "lines", camera=None, *,
                 radius=None, mass_colors=None, fragment_of_atom=None, ground_height=None,
                 show_ground: bool = True, hidden=None, background="gradient", builder=None,
                 positions=None, line_width: float | None = None, radius_scale: float = 0.3,
                 color_by: str = "atom"):
        if style not in STYLES:
            raise ValueError(f"style must be one of {STYLES}, got {style!r}")
        if color_by not in ("atom", "fragment"):
            raise ValueError(f"color_by must be 'atom' or 'fragment', got {color_by!r}")
        self.color_by = color_by
        for v, nm in ((width, "width"), (height, "height")):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= 8192:
                raise ValueError(f"{nm} must be an integer number of pixels in 16..8192, got {v!r}")
        ok, msg = rendering_available()
        if not ok:
            raise RenderUnavailable(msg)
        if runtime.current() is None:
            raise RuntimeError("Taichi is not initialised: build the simulation (finalize) before its Renderer")
        self.width, self.height, self.style = int(width), int(height), style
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
        # The automatic camera frames the objects as built (the same camera when a run is resumed
        # mid-way) and the path of the pendulum's bob; not the ground (the picture shows it behind),
        # nor the pivot (its rod may leave the picture at the top).
        env = np.isin(atom, np.fromiter(getattr(self.builder, "environment_atoms", ()) or (), dtype=np.int64))
        objects = np.nonzero(~hide & ~env)[0]
        frame_pts = np.concatenate([rest_x[objects if len(objects) else vis], self._swing(rest_x, sim)])
        pad = float(r[vis].max())
        lo_b, hi_b = frame_pts.min(axis=0) - pad, frame_pts.max(axis=0) + pad
        self.camera: Camera = camera_from(camera, lo_b, hi_b, self.width / self.height, points=frame_pts, pad=pad)
        s, u, f = self.camera.basis()
        self._hide_point = (self.camera.position - f * self.camera.distance).astype(np.float32)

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

        # ------------------------------------------------------------ GGUI window and fields
        self._win = _SharedWindow.acquire((self.width, self.height))
        self._window, self._canvas, self._scene = self._win["window"], self._win["canvas"], self._win["scene"]
        self._ti_camera = ti.ui.Camera()
        _LIVE.add(self)
        self._alloc_fields()
        self.timings: list[dict] = []
        self.frames = 0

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

    def _alloc_fields(self) -> None:
        """GGUI vertex fields, allocated once and refilled from numpy every frame (numpy staging
        buffers, also allocated once, assemble the data).

        GGUI also takes numpy arrays for spheres and lines, and then compiles its copy kernels
        once per process instead of once per field (~0.2 s each, so ~1 s for a new
        renderer's first frame), but each frame then costs ~7x more (8 ms against 1 ms per 12k
        line vertices, measured), so fields it is."""
        f4 = np.float32
        self._uploaded_colors = None
        ns, na, nc = len(self._sphere_idx), len(self._atom_links), len(self._cement_links)
        nt = len(self._surface_tris)
        self._b_sph, self._b_sph_col = np.zeros((ns, 3), f4), np.zeros((ns, 3), f4)
        self._b_sph_rad = self.radius[self._sphere_idx].astype(f4)
        self._b_al, self._b_al_col = np.zeros((2 * na, 3), f4), np.zeros((2 * na, 3), f4)
        self._b_cl, self._b_cl_col = np.zeros((2 * nc, 3), f4), np.zeros((2 * nc, 3), f4)

        verts2, cols2 = [], []
        if self._bg is None:
            bot, top = C.BACKGROUND_BOTTOM, C.BACKGROUND_TOP
            verts2.append(np.array([[0, 0], [1, 0], [1, 1], [0, 0], [1, 1], [0, 1]], f4))
            cols2.append(np.array([bot, bot, top, bot, top, top], f4))
        if self.show_ground:
            bg = (C.BACKGROUND_BOTTOM, C.BACKGROUND_TOP) if self._bg is None else (self._bg, self._bg)
            gv, gc = ground_screen_triangles(self.camera, self.width, self.height, self._ground_center(),
                                             self._ground_half(), self.ground_height, background=bg)
            verts2.append(gv)
            cols2.append(gc)
        v2 = np.concatenate(verts2) if verts2 else np.zeros((0, 2), f4)
        c2 = np.concatenate(cols2) if cols2 else np.zeros((0, 3), f4)
        self._n_2d = len(v2)
        fb = ti.FieldsBuilder()

        def vec(n, dim=3):
            f = ti.Vector.field(dim, dtype=ti.f32)
            fb.dense(ti.i, max(int(n), 1)).place(f)
            return f

        def sca(n):
            f = ti.field(dtype=ti.f32)
            fb.dense(ti.i, max(int(n), 1)).place(f)
            return f

        self._f_sph, self._f_sph_col, self._f_sph_rad = vec(ns), vec(ns), sca(ns)
        self._f_al, self._f_al_col = vec(2 * na), vec(2 * na)
        self._f_cl, self._f_cl_col = vec(2 * nc), vec(2 * nc)
        self._f_2d, self._f_2d_col = vec(self._n_2d, 2), vec(self._n_2d)
        if nt:
            self._f_tri, self._f_tri_n, self._f_tri_col = vec(3 * nt), vec(3 * nt), vec(3 * nt)
        self._tree = fb.finalize()
        if self._n_2d:
            self._f_2d.from_numpy(v2.astype(f4))
            self._f_2d_col.from_numpy(c2.astype(f4))
        if ns:
            self._f_sph_rad.from_numpy(self._b_sph_rad)

    def _ground_center(self):
        vis = ~self.hidden
        x = self._x0
        if not np.any(vis):
            return np.zeros(2)
        return 0.5 * (x[vis, :2].min(0) + x[vis, :2].max(0))

    def _ground_half(self) -> float:
        cam = self.camera
        c = cam.lookat
        return float(max(3.0 * np.linalg.norm(cam.position[:2] - c[:2]), cam.distance, 1e-3))

    # ------------------------------------------------------------------ per frame
    def _upload_colors(self, colors: np.ndarray) -> None:
        if self._uploaded_colors is not None and np.array_equal(colors, self._uploaded_colors):
            return
        col = colors.astype(np.float32)
        if len(self._sphere_idx):
            self._b_sph_col[...] = col[self._sphere_idx]
            self._f_sph_col.from_numpy(self._b_sph_col)
        if len(self._atom_links):
            p = self._pairs[self._atom_links]
            self._b_al_col[...] = (0.55 * col[p]).reshape(-1, 3)
            self._f_al_col.from_numpy(self._b_al_col)
        if len(self._surface_tris):
            self._f_tri_col.from_numpy(col[self._surface_tris].reshape(-1, 3))
        self._uploaded_colors = colors.copy()

    def _check_alive(self) -> None:
        if self._window is None:
            raise RuntimeError("this Renderer is closed")
        if self._generation != runtime.generation():
            raise RuntimeError("Taichi was re-initialised after this Renderer was built; build it again")

    def render(self, sim=None, *, positions=None, link_states=None, mass_colors=None,
               fragment_of_atom=None, fragments=None) -> np.ndarray:
        """Draw one frame of ``sim`` (default: the one given at construction; a Simulation or a
        State) and return it as an (H, W, 3) uint8 array, origin top-left. ``positions`` (N, 3) m
        and ``link_states`` (l,) override what is read from ``sim``; ``mass_colors`` /
        ``fragment_of_atom`` / ``fragments`` (lists of atom ids, as ``sim.fragments()``) recolour
        this frame."""
        self._check_alive()
        t0 = time.perf_counter()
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
        if (fragments is None and self.color_by == "fragment" and mass_colors is None
                and fragment_of_atom is None and hasattr(src, "fragments")):
            fragments = src.fragments()
        if mass_colors is None and fragment_of_atom is None and fragments is None:
            colors = self._default_colors
        else:
            colors = self._colors_for(mass_colors, fragment_of_atom, fragments)
        self._upload_colors(colors)
        xf = x.astype(np.float32)
        hide_pt = self._hide_point
        if len(self._sphere_idx):
            np.take(xf, self._sphere_idx, axis=0, out=self._b_sph)
            self._f_sph.from_numpy(self._b_sph)
        if len(self._atom_links):
            p = self._pairs[self._atom_links]
            v = xf[p]  # (l, 2, 3)
            broken = ls[self._atom_links] != 0
            if np.any(broken):
                v[broken] = hide_pt
            self._b_al[...] = v.reshape(-1, 3)
            self._f_al.from_numpy(self._b_al)
        if len(self._cement_links):
            p = self._pairs[self._cement_links]
            v = xf[p]
            d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
            col = C.cement_colors(d, self._c_rest, self._c_break, self._c_free).astype(np.float32)
            broken = ls[self._cement_links] != 0
            v[broken] = hide_pt
            self._b_cl[...] = v.reshape(-1, 3)
            self._b_cl_col[0::2] = col
            self._b_cl_col[1::2] = col
            self._f_cl.from_numpy(self._b_cl)
            self._f_cl_col.from_numpy(self._b_cl_col)
        if len(self._surface_tris):
            tv = xf[self._surface_tris]  # (t, 3, 3)
            nrm = np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])
            nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
            self._f_tri.from_numpy(tv.reshape(-1, 3))
            self._f_tri_n.from_numpy(np.repeat(nrm, 3, axis=0).astype(np.float32))
        t1 = time.perf_counter()
        self._draw()
        t2 = time.perf_counter()
        buf = self._window.get_image_buffer_as_numpy()  # the one read-back of this frame
        t3 = time.perf_counter()
        img = self._to_uint8(buf)
        t4 = time.perf_counter()
        self.frames += 1
        self.timings.append({"upload": t1 - t0, "submit": t2 - t1, "readback": t3 - t2, "convert": t4 - t3,
                             "total": t4 - t0})
        if len(self.timings) > 1000:
            del self.timings[:500]
        return img

    def _draw(self) -> None:
        cam, tc = self.camera, self._ti_camera
        tc.position(*cam.position)
        tc.lookat(*cam.lookat)
        tc.up(*cam.up)
        tc.fov(cam.fov)
        tc.z_near(cam.near)
        tc.z_far(cam.far)
        canvas, scene = self._canvas, self._scene
        canvas.set_background_color(tuple(C.BACKGROUND_TOP) if self._bg is None else self._bg)
        if self._n_2d:
            # Background gradient and ground, drawn in 2D under the 3D scene (the ground lies
            # below everything); a lit GGUI mesh covering the screen would cost ~75 ms per
            # light per frame on lavapipe.
            canvas.triangles(self._f_2d, per_vertex_color=self._f_2d_col)
        scene.set_camera(tc)
        s, u, f = cam.basis()
        dist = cam.distance
        key = cam.position + dist * (0.6 * s + 0.9 * u)
        # One light only: GGUI always adds a black one, and on lavapipe every light costs a
        # full pass of fragment shading.
        scene.ambient_light((0.40, 0.40, 0.42))
        scene.point_light(tuple(key), (0.78, 0.77, 0.74))
        if len(self._surface_tris):
            scene.mesh(self._f_tri, normals=self._f_tri_n, per_vertex_color=self._f_tri_col, two_sided=True)
        if len(self._sphere_idx):
            scene.particles(self._f_sph, radius=float(self.radius.mean()), per_vertex_color=self._f_sph_col,
                            per_vertex_radius=self._f_sph_rad)
        if len(self._atom_links):
            scene.lines(self._f_al, width=self._w_atom, per_vertex_color=self._f_al_col)
        if len(self._cement_links):
            scene.lines(self._f_cl, width=self._w_cement, per_vertex_color=self._f_cl_col)
        canvas.scene(scene)

    @staticmethod
    def _to_uint8(buf: np.ndarray) -> np.ndarray:
        """GGUI's (W, H, 4) float32 bottom-left buffer -> (H, W, 3) uint8, top-left origin.

        The flip and transpose move whole RGBA pixels (one uint32 each), about 3x faster than
        moving float channels."""
        w, h = buf.shape[0], buf.shape[1]
        src = buf if (buf.flags.writeable and buf.flags.c_contiguous and buf.dtype == np.float32) \
            else np.array(buf, dtype=np.float32, order="C")
        np.multiply(src, 255.0, out=src)
        src += 0.5
        np.clip(src, 0.0, 255.0, out=src)
        px = src.astype(np.uint8).view(np.uint32).reshape(w, h)
        rgba = np.ascontiguousarray(px.T[::-1]).view(np.uint8).reshape(h, w, 4)
        return np.ascontiguousarray(rgba[..., :3])

    # ------------------------------------------------------------------ helpers for users/tests
    def project(self, points):
        """Pixel coordinates (px, py, depth) of world points under this renderer's camera."""
        return project(points, self.camera, self.width, self.height)

    def timing_summary(self) -> dict:
        """Mean seconds per frame of each part (upload, submit, readback, convert, total)."""
        if not self.timings:
            return {}
        keys = self.timings[0].keys()
        return {k: float(np.mean([t[k] for t in self.timings])) for k in keys}

    def close(self) -> None:
        """Destroy the GGUI window and free the vertex fields."""
        if getattr(self, "_window", None) is None:
            return
        try:
            if getattr(self, "_tree", None) is not None and self._generation == runtime.generation():
                self._tree.destroy()
        finally:
            self._tree = None
            self._window = None
            _LIVE.discard(self)
            _SharedWindow.release(self._win)
            self._win = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
