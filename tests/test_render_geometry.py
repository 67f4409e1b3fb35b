"""Static render geometry (numpy only, no Vulkan): atom surfaces for the "solid" style, camera
framing and the screen-space ground."""

import sys

import numpy as np
import pytest

from tcement import atoms
from tcement.render import Camera, auto_camera, project
from tcement.render.geometry import atom_surface, ground_screen_triangles


def closed_and_outward(points, tris):
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    p = points[tris]
    c = points.mean(axis=0)
    vol = np.einsum("ij,ij->i", p[:, 0] - c, np.cross(p[:, 1] - c, p[:, 2] - c)).sum() / 6.0
    return bool(np.all(counts == 2)), vol


@pytest.fixture(params=["scipy", "no-scipy"])
def scipy_mode(request, monkeypatch):
    if request.param == "no-scipy":
        monkeypatch.setitem(sys.modules, "scipy.spatial", None)  # import raises ImportError
    return request.param


def test_cube_and_block_surfaces(scipy_mode):
    cube = atoms.cube(mesh=0.01)
    tris, closed = atom_surface(cube.positions)
    assert closed and len(tris) == 12
    ok, vol = closed_and_outward(cube.positions, tris)
    assert ok and vol == pytest.approx(1e-6, rel=1e-6)  # outward: positive volume of the unit cube
    block = atoms.parallelepiped(mesh=0.01)
    tris, closed = atom_surface(block.positions)
    ok, vol = closed_and_outward(block.positions, tris)
    assert ok and vol == pytest.approx(2 * 2 * 4 * 1e-6, rel=1e-6)
    if scipy_mode == "scipy":  # every mass on the boundary takes part (all but the 3 inside)
        assert len(np.unique(tris)) == 45 - 3


def test_flat_and_lineic_atoms(scipy_mode):
    lath = atoms.lath(mesh=0.01)
    tris, closed = atom_surface(lath.positions)
    assert not closed and len(tris) >= 2
    area = 0.5 * np.linalg.norm(np.cross(*(lath.positions[tris[:, 1:]] - lath.positions[tris[:, :1]]).transpose(1, 0, 2)),
                                axis=1).sum()
    assert area == pytest.approx(5e-4, rel=1e-6)  # the 1 x 5 mesh sheet
    assert atom_surface(atoms.helix(n_masses=20).positions, "helix") is None
    assert atom_surface(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]])) is None  # collinear


def test_auto_camera_frames_the_box():
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([0.4, 0.1, 0.3])
    for aspect in (16 / 9, 1.0, 0.5):
        cam = auto_camera(lo, hi, aspect)
        corners = np.array([[x, y, z] for x in (0, 0.4) for y in (0, 0.1) for z in (0, 0.3)])
        w, h = int(200 * aspect), 200
        px, py, depth = project(corners, cam, w, h)
        assert np.all(depth > 0)
        assert px.min() >= 0 and px.max() <= w and py.min() >= 0 and py.max() <= h
        assert (px.max() - px.min()) > 0.8 * w or (py.max() - py.min()) > 0.8 * h  # and fills it
        assert abs(px.max() + px.min() - w) < 0.05 * w and abs(py.max() + py.min() - h) < 0.05 * h  # centred
        assert cam.position[1] < 0 and cam.position[2] > 0.15  # from the front, above


def test_ground_triangles_cover_the_lower_picture():
    cam = Camera((0.5, -1.0, 0.6), (0.0, 0.0, 0.1), fov=40)
    v, c = ground_screen_triangles(cam, 320, 240, (0.0, 0.0), 2.0, 0.0)
    assert v.shape[1] == 2 and len(v) % 3 == 0 and c.shape == (len(v), 3)
    assert np.all((c >= 0) & (c <= 1))
    # the point of the ground straight below the look-at point is inside one of the triangles
    px, py, _ = project([[0.0, 0.0, 0.0]], cam, 320, 240)
    q = np.array([px[0] / 320, 1 - py[0] / 240])
    t = v.reshape(-1, 3, 2).astype(np.float64)

    def cross2(a, b):
        return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]

    d1 = cross2(t[:, 1] - t[:, 0], q - t[:, 0])
    d2 = cross2(t[:, 2] - t[:, 1], q - t[:, 1])
    d3 = cross2(t[:, 0] - t[:, 2], q - t[:, 2])
    inside = ((d1 >= 0) & (d2 >= 0) & (d3 >= 0)) | ((d1 <= 0) & (d2 <= 0) & (d3 <= 0))
    assert inside.any()


def tile_by_tile(camera, width, height, center_xy, half, ground_z):
    """The ground's screen triangles computed one tile at a time (the plain form of
    ground_screen_triangles): clip, project, cull, shade, fan."""
    from tcement.render import colors as C
    from tcement.render.geometry import _clip_polygon, ground_quads

    quads, col, _ = ground_quads(center_xy, half, ground_z)
    f = camera.basis()[2]
    ld = np.array([0.35, -0.45, 0.82]) / np.linalg.norm([0.35, -0.45, 0.82])
    lambert = 0.72 + 0.28 * max(float(ld[2]), 0.0)
    near = max(camera.near, 0.02 * camera.distance)
    tris, cols = [], []
    for quad, c in zip(quads, col):
        depth = (quad - camera.position) @ f
        poly = None if np.all(depth < near) else _clip_polygon(np.concatenate([quad, np.tile(c, (4, 1))], 1), depth, near)
        if poly is None:
            continue
        px, py, _ = project(poly[:, :3], camera, width, height)
        if np.all(px < 0) or np.all(px > width) or np.all(py < 0) or np.all(py > height):
            continue
        v = np.stack([px / width, 1.0 - py / height], axis=1)
        fade = np.clip((np.max(np.abs(poly[:, :2] - np.asarray(center_xy)), axis=1) / half - 0.55) / 0.45, 0, 1)[:, None]
        bg = C.BACKGROUND_BOTTOM[None] * (1 - v[:, 1:2]) + C.BACKGROUND_TOP[None] * v[:, 1:2]
        rgb = (1 - fade) * (lambert * poly[:, 3:6]) + fade * bg
        for i in range(1, len(v) - 1):
            tris.append(v[[0, i, i + 1]])
            cols.append(rgb[[0, i, i + 1]])
    return np.concatenate(tris).astype(np.float32), np.clip(np.concatenate(cols), 0, 1).astype(np.float32)


@pytest.mark.parametrize("position, lookat", [((0.5, -1.0, 0.5), (0.0, 0.0, 0.2)),  # near plane cuts tiles
                                              ((0.3, -0.4, 0.05), (0.0, 0.3, 0.0)),  # grazing, close
                                              ((0.0, -0.2, 3.0), (0.0, 0.0, 0.0)),  # from high above
                                              ((2.0, 1.0, -0.3), (0.0, 0.0, 0.1))])  # from below the ground
def test_ground_tiles_computed_together_equal_tiles_computed_alone(position, lookat):
    """The viewer recomputes the ground whenever its camera moves, so the tiles are computed
    together; every vertex and colour must be bit for bit what each tile gives alone (the offscreen
    frames stay the same), in the same order."""
    cam = Camera(position, lookat, (0, 0, 1), 45)
    half = max(3 * np.linalg.norm(np.subtract(position, lookat)[:2]), cam.distance)
    got = ground_screen_triangles(cam, 320, 180, (0.05, -0.1), half, 0.0)
    want = tile_by_tile(cam, 320, 180, (0.05, -0.1), half, 0.0)
    assert len(got[0]) == len(want[0]) > 0
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
