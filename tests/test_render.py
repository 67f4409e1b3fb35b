"""Offscreen rendering: objects where the camera puts them, the ground under them,
broken links not drawn, cement coloured by zone, rendering leaves the physics alone.

Skipped only where :func:`tcement.render.rendering_available` says there is no Vulkan."""

from pathlib import Path

import numpy as np
import pytest
import taichi as ti

import tcement as tc
from tcement.render import (Camera, Renderer, RenderUnavailable, cement_colors, cement_zone, project,
                            rendering_available)
from tcement.render import colors as C
from tcement.render import renderer as R

OK, WHY = rendering_available()
needs_vulkan = pytest.mark.skipif(not OK, reason=WHY)

ROOT = Path(__file__).resolve().parents[1]
WHITE = (1.0, 1.0, 1.0)
W, H = 320, 240


def non_background(img, bg=WHITE, tol=4):
    ref = np.round(np.asarray(bg) * 255).astype(int)
    return np.any(np.abs(img.astype(int) - ref) > tol, axis=2)


def cube_sim(z0=0.3, size=0.1):
    """8 masses on a cube's corners (edges and body diagonals linked), floating at z0, no gravity."""
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * size
    ids = b.add_masses(corners + [0.0, 0.0, z0], 0.01, atom=0)
    d = np.linalg.norm(corners[:, None] - corners[None], axis=2)
    i, j = np.nonzero(np.triu((np.abs(d - size) < 1e-9) | (np.abs(d - size * np.sqrt(3)) < 1e-9)))
    b.add_links(np.stack([ids[i], ids[j]], 1), tc.ViscoElastic(stiffness=50.0, damping=0.01))
    return b.finalize(dt=1e-4, precision="f64")


@pytest.fixture(scope="module")
def cube():
    """One cube simulation shared by the tests that only draw it (building one costs seconds)."""
    sim = cube_sim()
    yield sim
    sim.close()


CUBE_CAMERA = {"position": (0.35, -0.55, 0.62), "lookat": (0.05, 0.05, 0.3), "up": (0, 0, 1), "fov": 45}


def test_rendering_available_reports_a_reason():
    ok, msg = rendering_available()
    assert isinstance(ok, bool) and isinstance(msg, str) and msg and "\n" not in msg
    if not ok:
        assert "apt-get install" in msg and "mesa-vulkan-drivers" in msg


def test_missing_vulkan_raises_render_unavailable(cube, monkeypatch):
    sim = cube
    monkeypatch.setattr(R, "rendering_available", lambda: (False, "rendering disabled: no Vulkan; apt-get ..."))
    with pytest.raises(RenderUnavailable, match="no Vulkan"):
        Renderer(sim, W, H)
    assert issubclass(RenderUnavailable, RuntimeError)


@needs_vulkan
def test_window_failure_becomes_render_unavailable(cube, monkeypatch):
    sim = cube

    def broken(*a, **k):
        raise RuntimeError("Vulkan must be available for GGUI")

    monkeypatch.setattr(ti.ui, "Window", broken)
    with pytest.raises(RenderUnavailable, match="mesa-vulkan-drivers"):
        Renderer(sim, W, H)


def test_camera_maths_match_taichi():
    cam = Camera(CUBE_CAMERA["position"], CUBE_CAMERA["lookat"], CUBE_CAMERA["up"], CUBE_CAMERA["fov"])
    tcam = ti.ui.Camera()
    tcam.position(*cam.position)
    tcam.lookat(*cam.lookat)
    tcam.up(*cam.up)
    tcam.fov(cam.fov)
    tcam.z_near(cam.near)
    tcam.z_far(cam.far)
    aspect = W / H
    v_ti = np.array(tcam.get_view_matrix())  # row-vector convention
    p_ti = np.array(tcam.get_projection_matrix(aspect))
    pts = np.random.default_rng(1).uniform(-0.2, 0.6, (20, 3))
    h = np.c_[pts, np.ones(len(pts))]
    clip_ti = h @ v_ti @ p_ti
    clip = h @ cam.view_matrix().T @ cam.projection_matrix(aspect).T
    # x, y and w (the parts that decide where a point lands) agree; GGUI's depth is its own.
    np.testing.assert_allclose(clip[:, [0, 1, 3]], clip_ti[:, [0, 1, 3]], rtol=1e-5, atol=1e-6)


@needs_vulkan
def test_objects_land_where_the_camera_puts_them_and_ground_is_below(cube):
    sim = cube
    x = sim.positions()
    with Renderer(sim, W, H, camera=CUBE_CAMERA, background=WHITE, show_ground=False) as r:
        img = r.render(sim)
        assert img.shape == (H, W, 3) and img.dtype == np.uint8
        px, py, depth = project(x, r.camera, W, H)
        assert np.all(depth > 0)
        rad = r.radius[0] / np.min(depth) / np.tan(np.radians(r.camera.fov) / 2) * 0.5 * H
    mask = non_background(img)
    ys, xs = np.nonzero(mask)
    assert len(xs) > 300, "the cube was not drawn"
    m = rad + 3.0
    assert xs.min() >= px.min() - m and xs.max() <= px.max() + m
    assert ys.min() >= py.min() - m and ys.max() <= py.max() + m
    # ... and it fills that region (each projected mass has drawn pixels around it)
    for u, v in zip(px, py):
        assert mask[int(v) - 2:int(v) + 3, int(u) - 2:int(u) + 3].any()

    with Renderer(sim, W, H, camera=CUBE_CAMERA, background=WHITE, ground_height=0.0) as r:
        img_g = r.render(sim)
        gx, gy, _ = project([[0.05, 0.05, 0.0]], r.camera, W, H)  # the ground under the cube
    u, v = int(gx[0]), int(gy[0])
    assert v > py.max() + m, "test set-up: the ground point should appear below the cube"
    pix = img_g[v, u].astype(float) / 255
    assert non_background(img_g)[v, u]
    # one of the two (shaded) checker tones
    tones = [C.GROUND_LIGHT, C.GROUND_DARK]
    ratio = [np.ptp(pix / t) for t in tones]
    assert min(ratio) < 0.03, (pix, ratio)
    # above the far edge of the ground (faded into the background) there is only background
    assert not non_background(img_g)[:5].any()
    # the objects are drawn over the ground, in the same place
    same = non_background(img_g) & mask
    assert same.sum() > 0.9 * mask.sum() or np.array_equal(img_g[mask], img[mask])


def two_pair_sim():
    """Two pairs of masses 0.5 m apart, each joined by a cement link: the upper one with rest
    length 0.1 m (far beyond free_ratio * rest: it latches broken at the first step), the lower
    one at its rest length (intact)."""
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    i = b.add_mass((0.0, 0.0, 0.6), 0.01)
    j = b.add_mass((0.5, 0.0, 0.6), 0.01)
    k = b.add_mass((0.0, 0.0, 0.4), 0.01)
    m = b.add_mass((0.5, 0.0, 0.4), 0.01)
    b.add_link(i, j, tc.Cement(stiffness=100.0), rest_length=0.1)
    b.add_link(k, m, tc.Cement(stiffness=100.0), rest_length=0.5)
    sim = b.finalize(dt=1e-4, precision="f64")
    sim.step(1)
    return sim


@needs_vulkan
def test_broken_cement_link_is_not_drawn():
    sim = two_pair_sim()
    assert sim.link_states().tolist() == [1, 0]
    cam = {"position": (0.25, -1.4, 0.5), "lookat": (0.25, 0.0, 0.5), "fov": 40}
    with Renderer(sim, W, H, camera=cam, background=WHITE, show_ground=False) as r:
        img = r.render(sim)
        img_all = r.render(sim, link_states=np.zeros(2, np.int32))  # as if both were intact
        px, py, _ = r.project(sim.positions())
    t = np.linspace(0.3, 0.7, 25)

    def drawn(im, a, b):
        us = np.round(px[a] + t * (px[b] - px[a]) - 0.5).astype(int)
        vs = np.round(py[a] + t * (py[b] - py[a]) - 0.5).astype(int)
        nb = non_background(im)
        return [bool(nb[v - 1:v + 2, u].any()) for u, v in zip(us, vs)], (us, vs)

    on_broken, _ = drawn(img, 0, 1)
    on_intact, (us, vs) = drawn(img, 2, 3)
    on_broken_if_intact, _ = drawn(img_all, 0, 1)
    assert all(on_intact), "the intact link should be drawn"
    assert all(on_broken_if_intact), "the same segment is drawn while the link is intact"
    assert not any(on_broken), "a broken link must not be drawn"
    for u, v in zip(px, py):  # all four masses are still drawn
        assert non_background(img)[int(v), int(u)]
    # the intact link sits at its rest length: zone 2 (cohesion), drawn green
    mid = img[vs[12] - 1:vs[12] + 2, us[12]].astype(int)
    g = mid[np.argmax(mid[:, 1] - mid[:, 0])]
    assert g[1] > g[0] + 60 and g[1] > g[2] + 60


def test_cement_zone_colours():
    rest, dbreak, dfree = 1.0, 1.03, 1.06
    d = np.array([0.98, 1.0, 1.015, 1.0299, 1.04, 1.07])
    z = cement_zone(d, rest, dbreak, dfree)
    assert z.tolist() == [1, 2, 2, 2, 3, 4]
    c = cement_colors(d, np.full(6, rest), np.full(6, dbreak), np.full(6, dfree))
    np.testing.assert_allclose(c[0], C.CEMENT_COMPRESSION)
    np.testing.assert_allclose(c[1], C.CEMENT_COHESION_LOW)
    assert c[3][0] > 0.95 and c[3][1] > 0.85  # near d_break: yellow
    np.testing.assert_allclose(c[4], C.CEMENT_REPULSION)
    # half way from d0 to d_break: half way from green to yellow; past d_free (zone 4, until the
    # link latches broken): red like zone 3
    np.testing.assert_allclose(c[2], 0.5 * (C.CEMENT_COHESION_LOW + C.CEMENT_COHESION_HIGH))
    np.testing.assert_allclose(c[5], C.CEMENT_REPULSION)
    np.testing.assert_allclose(cement_colors([1.03], [1.0], [1.03], [1.06])[0], C.CEMENT_REPULSION)


@needs_vulkan
def test_rendering_does_not_change_the_physics():
    def build():
        b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81))
        a = b.add_masses([[0, 0, 0.2], [0.05, 0, 0.2], [0.025, 0.04, 0.2], [0.025, 0.015, 0.24]], 0.01, atom=0)
        c = b.add_masses([[0, 0, 0.15], [0.05, 0, 0.15]], 0.01, atom=1)
        b.add_links([[a[0], a[1]], [a[1], a[2]], [a[0], a[2]], [a[0], a[3]], [a[1], a[3]], [a[2], a[3]]],
                    tc.ViscoElastic(stiffness=200.0, damping=0.01))
        b.add_links([[a[0], c[0]], [a[1], c[1]]], tc.Cement(stiffness=50.0, damping=0.005))
        b.add_link(c[0], c[1], tc.ViscoElastic(stiffness=200.0, damping=0.01))
        return b.finalize(dt=2e-4, precision="f32", steps_per_launch=1)

    plain, drawn = build(), build()
    with Renderer(drawn, 160, 120, style="solid") as r, Renderer(drawn, 160, 120, style="lines") as r2:
        for _ in range(5):
            plain.step(18)
            drawn.step(18)
            r.render(drawn)
            r2.render(drawn)
    assert np.array_equal(plain.positions(), drawn.positions())
    assert np.array_equal(plain.previous_positions(), drawn.previous_positions())
    assert np.array_equal(plain.link_states(), drawn.link_states())


@needs_vulkan
def test_solid_style_hidden_masses_and_auto_camera(cube):
    sim = cube
    with Renderer(sim, W, H, style="solid", background=WHITE, show_ground=False) as r:
        img = r.render(sim)
        px, py, _ = r.project(sim.positions())
    mask = non_background(img)
    assert mask.sum() > 2000  # a filled surface, not just spheres
    # the automatic camera keeps everything inside the picture, with a margin
    assert px.min() > 0.03 * W and px.max() < 0.97 * W and py.min() > 0.03 * H and py.max() < 0.97 * H
    # a hidden mass is not drawn
    sim.builder.hidden_masses.append(np.arange(8))
    try:
        with Renderer(sim, W, H, camera=CUBE_CAMERA, background=WHITE, show_ground=False, hidden=None) as r:
            img = r.render(sim)
    finally:
        sim.builder.hidden_masses.pop()
    assert not non_background(img).any()


def hue(rgb):
    v = np.asarray(rgb, dtype=float)
    return v / np.linalg.norm(v)


@needs_vulkan
def test_mass_colors_and_fragments_colour_the_masses(cube):
    """At each mass's projected centre the sphere has the colour asked for, up to shading:
    the fragment_of_atom colour by default, mass_colors when given, the colour of the fragment
    (its lowest atom id) with ``fragments``."""
    sim = cube
    with Renderer(sim, W, H, camera=CUBE_CAMERA, background=WHITE, show_ground=False,
                  fragment_of_atom={0: 5}) as r:
        px, py, _ = r.project(sim.positions())
        imgs = {"default": r.render(sim), "red": r.render(sim, mass_colors=np.tile([1.0, 0.0, 0.0], (8, 1))),
                "fragments": r.render(sim, fragments=[[0]])}
    want = {"default": C.PALETTE[5], "red": (1.0, 0.0, 0.0), "fragments": C.PALETTE[0]}
    for name, img in imgs.items():
        for u, v in zip(px, py):
            pix = img[int(v), int(u)].astype(float)
            assert pix.max() > 150, (name, pix)  # lit, not a shadow or the background
            assert hue(pix) @ hue(want[name]) > 0.999, (name, pix, want[name])


@needs_vulkan
def test_renderer_options_are_checked(cube):
    sim = cube
    with pytest.raises(ValueError, match="style"):
        Renderer(sim, W, H, style="wireframe")
    with pytest.raises(ValueError, match="width"):
        Renderer(sim, 0, H)
    with pytest.raises(ValueError, match="fov"):
        Renderer(sim, W, H, camera={"position": (1, 1, 1), "lookat": (0, 0, 0), "fov": 200})
    with pytest.raises(ValueError, match="mass_colors"):
        Renderer(sim, W, H, mass_colors=np.zeros((3, 3)))
    with Renderer(sim, 64, 48, fragment_of_atom={0: 5}) as r:
        img = r.render(sim, mass_colors=np.tile([1.0, 0.0, 0.0], (8, 1)))
        assert img.shape == (48, 64, 3)
        assert r.render(sim, fragments=[[0]]).shape == (48, 64, 3)
    with pytest.raises(ValueError, match="color_by"):
        Renderer(sim, W, H, color_by="mass")
    with pytest.raises(RuntimeError, match="closed"):
        r.render(sim)
    # GGUI holds one window per process: same-size renderers share it, and one of another size
    # reopens it at its size while the first stays open (a notebook re-running a cell); each
    # draws its own picture, the same as before the other size was drawn
    from tcement.render.window import SharedWindow

    with Renderer(sim, 64, 48, camera=CUBE_CAMERA) as a:
        first = a.render(sim)
        with Renderer(sim, 64, 48, style="solid") as b_:
            assert a.render(sim).shape == b_.render(sim).shape == (48, 64, 3)
        opened = SharedWindow.opened
        c = Renderer(sim, 80, 60, camera=CUBE_CAMERA)  # not closed, as a notebook cell leaves it
        assert c.render(sim).shape == (60, 80, 3)
        assert np.array_equal(a.render(sim), first)
        assert c.render(sim).shape == (60, 80, 3)
        assert SharedWindow.opened == opened + 3  # 80x60, 64x48 again, 80x60 again
    assert c.render(sim).shape == (60, 80, 3)
    c.close()
    # the window stays open, unused, for the next renderer of its size (tests/test_render_warm.py)
    assert SharedWindow.idle() and SharedWindow.entry["size"] == (80, 60) and not SharedWindow.users


def hue_at(img, px, py):
    return [hue(img[int(v), int(u)].astype(float)) for u, v in zip(px, py)]


@needs_vulkan
def test_colour_modes_speed_stretch_and_cement_zone(cube):
    """"speed": a fast mass at the top of the scale, still ones at its bottom; "stretch": links
    all 1 % longer (or shorter) than when the drawing was built tint everything red (or blue) by
    the signed square-root scale; "cement_zone": the masses of an intact cement link at rest take
    the zone-2 colour, those of a broken one stay neutral."""
    sim = cube
    x0, xp0 = sim.positions(), sim.previous_positions()
    with Renderer(sim, W, H, camera=CUBE_CAMERA, background=WHITE, show_ground=False, color_by="speed") as r:
        px, py, _ = r.project(x0)
        v = np.zeros((8, 3))
        v[0] = (0.0, 0.0, 2.0 * r.drawing.speed_full)
        sim.set_velocities(v)
        try:
            speed = r.render(sim)
        finally:
            sim.set_positions(x0, previous=xp0)
        r.color_by = "stretch"
        c = x0.mean(axis=0)
        longer = r.render(sim, positions=c + 1.01 * (x0 - c))
        shorter = r.render(sim, positions=c + 0.99 * (x0 - c))
        with pytest.raises(ValueError, match="color_by"):
            r.color_by = "mass"
    got = hue_at(speed, px, py)
    assert got[0] @ hue(C.SPEED_SCALE[-1]) > 0.995, got[0]
    assert all(g @ hue(C.SPEED_SCALE[0]) > 0.995 for g in got[1:]), got
    for img, e in ((longer, 0.5), (shorter, -0.5)):  # 1 % of the 2 % full-colour strain
        want = hue(C.strain_colors([e])[0])
        assert all(g @ want > 0.999 for g in hue_at(img, px, py)), (e, hue_at(img, px, py))

    # a broken cement link (i-j), and a chain q-k-m: k-m at rest (zone 2), q-k in zone 3, intact
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    i, j = b.add_mass((0.0, 0.0, 0.6), 0.01), b.add_mass((0.5, 0.0, 0.6), 0.01)
    q, k, m = (b.add_mass((x, 0.0, 0.4), 0.01) for x in (-0.5, 0.0, 0.5))
    b.add_link(i, j, tc.Cement(stiffness=100.0), rest_length=0.1)
    b.add_link(k, m, tc.Cement(stiffness=100.0), rest_length=0.5)
    b.add_link(q, k, tc.Cement(stiffness=100.0), rest_length=0.5 / 1.045)  # between break (1.03) and free (1.06)
    chain = b.finalize(dt=1e-4, precision="f64")
    try:
        chain.step(1)
        assert list(chain.link_states()) == [1, 0, 0]
        cam = {"position": (0.0, -2.2, 0.5), "lookat": (0.0, 0.0, 0.5), "fov": 40}
        with Renderer(chain, W, H, camera=cam, background=WHITE, show_ground=False, color_by="cement_zone") as r:
            img = r.render(chain)
            qx, qy, _ = r.project(chain.positions())
    finally:
        chain.close()
    got = hue_at(img, qx, qy)
    assert all(g @ hue(C.NEUTRAL_COLOR) > 0.999 for g in got[:2]), got  # the broken link's masses
    # each mass: its most stretched intact link's zone (k has one in zone 2 and one in zone 3)
    for g, want in zip(got[2:], (C.CEMENT_REPULSION, C.CEMENT_REPULSION, C.CEMENT_COHESION_LOW)):
        assert g @ hue(want) > 0.995, (got, want)


@needs_vulkan
def test_a_movable_camera_draws_what_a_drawing_built_for_that_camera_draws(cube):
    """set_camera: the ground's screen triangles and the light follow the new camera, the room
    kept for other views covers no pixel (the picture equals a fresh renderer's); a drawing built
    for one camera refuses a view whose ground needs more triangles than it has room for."""
    sim = cube
    near = Camera((0.4, -0.5, 0.55), (0.05, 0.05, 0.2), (0, 0, 1), 45)
    far = Camera((0.9, -1.4, 0.9), (0.05, 0.05, 0.25), (0, 0, 1), 40)
    with Renderer(sim, W, H, camera=near, ground_height=0.0, movable_camera=True) as moved:
        first = moved.render(sim)
        moved.drawing.set_camera(far)
        again = moved.render(sim)
        with Renderer(sim, W, H, camera=far, ground_height=0.0) as fresh:
            want = fresh.render(sim)
            top = Camera((0.05, 0.05, 3.0), (0.05, 0.05, 0.0), (0, 1, 0), 90)  # the ground fills the picture
            with pytest.raises(ValueError, match="movable_camera"):
                fresh.drawing.set_camera(top)
            assert np.array_equal(fresh.render(sim), want)  # a refused camera changes nothing
    assert not np.array_equal(first, again)
    assert np.array_equal(again, want)


@needs_vulkan
def test_a_hidden_ceiling_is_drawn_as_a_faint_slab():
    """Fixed hidden masses (the columns' invisible ceiling block) are drawn as a pale slab where
    they are, in the automatic camera's view; hidden mobile masses stay unseen, and
    show_ceiling=False leaves the slab out."""
    from tcement.render.ceiling import SLAB_COLOR, slab_boxes

    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.1
    b.add_masses(corners + [0.0, 0.0, 0.3], 0.01, atom=0)
    top = b.add_masses(corners[corners[:, 2] == 0] + [0.0, 0.0, 0.45], 0.01, fixed=np.ones(4, bool), atom=1)
    b.add_links([[0, 1], [int(top[0]), int(top[1])]], tc.ViscoElastic(stiffness=50.0))
    b.hidden_masses.append(top)
    sim = b.finalize(dt=1e-4, precision="f64")
    try:
        (lo, hi), = slab_boxes(b, sim.positions())
        assert np.allclose(lo, [-0.05, -0.05, 0.45]) and np.allclose(hi, [0.15, 0.15, 0.45])  # widened
        with Renderer(sim, W, H, background=WHITE, show_ground=False) as r:
            img = r.render(sim)
            px, py, _ = r.project([[0.05, 0.05, 0.45], [-0.04, -0.04, 0.45], [0.14, 0.14, 0.45]])
        assert np.all((px > 0) & (px < W) & (py > 0) & (py < H))  # the automatic camera shows it
        pix = img[int(py[0]), int(px[0])].astype(float)
        assert non_background(img)[int(py[0]), int(px[0])] and hue(pix) @ hue(SLAB_COLOR) > 0.999
        assert pix.min() > 150  # faint: pale, not dark
        with Renderer(sim, W, H, camera=r.camera, background=WHITE, show_ground=False, show_ceiling=False) as r2:
            assert not non_background(r2.render(sim))[int(py[0]), int(px[0])]
    finally:
        sim.close()


@needs_vulkan
def test_a_moving_camera_draws_the_same_picture_for_the_same_scene_and_camera():
    """The medium column (atom surfaces, the ceiling slab, cement lines, spheres, the 2D ground) seen
    by 12 cameras in turn, six times over: each camera gives the same picture every time. With
    ti.ui's own draw calls (a new, partly uninitialised buffer each call) a mesh went missing in
    some of these frames and not in others."""
    from tcement.config import load_config
    from tcement.scenes import build_scene

    cfg = load_config(ROOT / "configs" / "column_breaks_in_three.yaml")
    sim = build_scene(cfg)
    try:
        with Renderer(sim, 240, 135, style="solid", movable_camera=True) as r:
            c0 = r.camera
            cams = [Camera(c0.lookat + (1.0 + 0.04 * k) * (c0.position - c0.lookat), c0.lookat + [0.004 * k, 0, 0],
                           c0.up, c0.fov) for k in range(12)]
            first = []
            for c in cams:
                r.drawing.set_camera(c)
                first.append(r.render(sim))
            for rep in range(5):
                for k, c in enumerate(cams):
                    r.drawing.set_camera(c)
                    assert np.array_equal(r.render(sim), first[k]), (rep, k)
    finally:
        sim.close()


@needs_vulkan
def test_colour_mode_damage_shows_the_worn_joints():
    """"damage": the masses of an intact cement link worn to damage 0.5 take the scale's colour
    at 0.5; those of a sound link and those of a link broken by fatigue stay neutral."""
    law = tc.Fatigue(exponent=1.0, endurance=0.0)  # one cycle from rest to f adds f
    cement = tc.Cement(stiffness=100.0, peak_ratio=1.02, fatigue=law)
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    ends = []
    for z, f, cycles in ((0.7, 0.5, 1), (0.5, 0.0, 0), (0.3, 0.6, 2)):
        a, c = b.add_mass((-0.25, 0.0, z), 0.01, fixed=True), b.add_mass((0.25, 0.0, z), 0.01)
        b.add_link(a, c, cement, rest_length=0.5)
        if cycles:  # triangles from rest to f and back, 1 ms each way
            times = np.arange(2 * cycles + 1) * 1e-3
            stretch = np.where(np.arange(2 * cycles + 1) % 2 == 1, f * 0.02 * 0.5, 0.0)
            b.drive([c], tc.Samples(times=times, displacements=[(s, 0.0, 0.0) for s in stretch]))
        ends.append((a, c))
    sim = b.finalize(dt=1e-4, precision="f64")
    try:
        sim.step(60)
        assert list(sim.link_states()) == [0, 0, 1]
        assert sim.damages()[0] == pytest.approx(0.5, abs=1e-6) and sim.damages()[1] == 0.0
        cam = {"position": (0.0, -2.2, 0.5), "lookat": (0.0, 0.0, 0.5), "fov": 40}
        with Renderer(sim, W, H, camera=cam, background=WHITE, show_ground=False, color_by="damage") as r:
            img = r.render(sim)
            px, py, _ = r.project(sim.positions())
    finally:
        sim.close()
    got = hue_at(img, px, py)
    worn = hue(C.damage_colors([0.5])[0])
    assert worn @ hue(C.NEUTRAL_COLOR) < 0.95  # the two colours are told apart
    for k, (a, c) in enumerate(ends):
        want = worn if k == 0 else hue(C.NEUTRAL_COLOR)
        assert got[a] @ want > 0.995 and got[c] @ want > 0.995, (k, got[a], got[c])
