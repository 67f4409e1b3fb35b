"""Static geometry for the renderer (numpy only): the closed surface of each atom for the "solid"
style, and the ground plane as a checkerboard of quads."""

from __future__ import annotations

import numpy as np

from . import colors as C

#: Atom names drawn as masses and lines even in the "solid" style (their convex hull would hide
#: the shape: a helix is a thin spring).
LINEIC_ATOMS = ("helix",)
#: Cells along each side of the ground's checkerboard (the default tile size).
GROUND_CELLS = 24


def _plane_basis(n: np.ndarray):
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def _hull_2d(p: np.ndarray) -> np.ndarray:
    """Indices of the 2-D convex hull of ``p`` (m, 2), counter-clockwise (monotone chain)."""
    order = np.lexsort((p[:, 1], p[:, 0]))

    def cross(o, a, b):
        return (p[a, 0] - p[o, 0]) * (p[b, 1] - p[o, 1]) - (p[a, 1] - p[o, 1]) * (p[b, 0] - p[o, 0])

    lower: list[int] = []
    for i in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= 0:
            lower.pop()
        lower.append(int(i))
    upper: list[int] = []
    for i in order[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= 0:
            upper.pop()
        upper.append(int(i))
    return np.array(lower[:-1] + upper[:-1], dtype=np.int64)


def _triangulate_2d(p2: np.ndarray) -> np.ndarray:
    """Triangles (t, 3) covering the convex hull of 2-D points, using every point when scipy is
    there (Delaunay), else a fan over the hull vertices."""
    try:
        from scipy.spatial import Delaunay, QhullError

        try:
            return np.asarray(Delaunay(p2).simplices, dtype=np.int64)
        except (QhullError, ValueError):
            pass
    except ImportError:
        pass
    h = _hull_2d(p2)
    if len(h) < 3:
        return np.zeros((0, 3), np.int64)
    return np.array([[h[0], h[i], h[i + 1]] for i in range(1, len(h) - 1)], dtype=np.int64)


def _hull_planes(p: np.ndarray, tol: float):
    """Supporting planes (unit outward normal n, offset o with n.x <= o) of the convex hull."""
    try:
        from scipy.spatial import ConvexHull, QhullError

        try:
            eq = ConvexHull(p).equations  # n.x + c <= 0 inside
            return eq[:, :3], -eq[:, 3]
        except (QhullError, ValueError):
            return None
    except ImportError:
        pass
    # Without scipy: every plane through 3 points with all the others on one side (n <= ~60).
    n = len(p)
    i, j, k = np.array([c for c in _combinations3(n)]).T
    nrm = np.cross(p[j] - p[i], p[k] - p[i])
    ln = np.linalg.norm(nrm, axis=1)
    ok = ln > tol * tol
    nrm, i = nrm[ok] / ln[ok, None], i[ok]
    off = np.einsum("ij,ij->i", nrm, p[i])
    side = p @ nrm.T - off[None, :]
    up = np.all(side <= tol, axis=0)
    dn = np.all(side >= -tol, axis=0)
    normals = np.concatenate([nrm[up], -nrm[dn]])
    offsets = np.concatenate([off[up], -off[dn]])
    return (normals, offsets) if len(normals) else None


def _combinations3(n):
    for a in range(n):
        for b in range(a + 1, n):
            for c in range(b + 1, n):
                yield a, b, c


def atom_surface(points, name: str = "") -> tuple[np.ndarray, bool] | None:
    """Triangles (t, 3) of local point indices forming the surface of one atom, and whether it is
    a closed volume (False: a flat sheet, drawn two-sided). None when the atom has no surface
    (fewer than 3 points, collinear, or a lineic atom).

    The surface is the convex hull of the rest positions; each hull face is re-triangulated with
    every mass lying on it, so a face deforms with all of its masses, not only its corners."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 3 or name in LINEIC_ATOMS:
        return None
    c = p.mean(axis=0)
    q = p - c
    scale = float(np.max(np.linalg.norm(q, axis=1)))
    if scale <= 0:
        return None
    tol = 1e-4 * scale
    _, sv, vt = np.linalg.svd(q, full_matrices=False)
    if sv[1] <= 1e-6 * sv[0]:
        return None  # collinear
    if len(p) == 3 or sv[2] <= 1e-6 * sv[0]:  # flat sheet: triangulate in its plane
        tri = _triangulate_2d(np.stack([q @ vt[0], q @ vt[1]], axis=1))
        return (tri, False) if len(tri) else None
    planes = _hull_planes(p, tol)
    if planes is None:
        return None
    normals, offsets = planes
    # Merge the (triangulated) hull facets into distinct planes.
    groups: list[tuple[np.ndarray, float]] = []
    for nrm, off in zip(normals, offsets):
        if not any(float(nrm @ gn) > 1.0 - 1e-6 and abs(off - go) < tol for gn, go in groups):
            groups.append((nrm, float(off)))
    tris = []
    for nrm, off in groups:
        on = np.nonzero(np.abs(p @ nrm - off) < tol)[0]
        if len(on) < 3:
            continue
        e1, e2 = _plane_basis(nrm)
        p2 = np.stack([p[on] @ e1, p[on] @ e2], axis=1)
        t = on[_triangulate_2d(p2)]
        if not len(t):
            continue
        fn = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
        flip = fn @ nrm < 0
        t[flip] = t[flip][:, [0, 2, 1]]
        area = np.linalg.norm(fn, axis=1)
        tris.append(t[area > tol * tol])
    if not tris:
        return None
    return np.concatenate(tris).astype(np.int64), True


def nice_step(x: float) -> float:
    """The 1-2-5 number closest below ``x``."""
    if x <= 0:
        return 1.0
    e = np.floor(np.log10(x))
    m = x / 10 ** e
    return float((5.0 if m >= 5 else 2.0 if m >= 2 else 1.0) * 10 ** e)


def ground_quads(center_xy, half: float, height: float, cells: int = GROUND_CELLS, step: float | None = None):
    """Checkerboard ground tiles at z = ``height`` (m): corners (q, 4, 3) counter-clockwise seen
    from above, colours (q, 3) and the tile size (m; default the 1-2-5 size giving about ``cells``
    tiles across). Tiles are aligned with the world grid."""
    step = nice_step(2.0 * half / cells) if step is None else float(step)
    cx, cy = (np.round(np.asarray(center_xy, dtype=np.float64) / step) * step)
    k = max(int(np.ceil(half / step)), 1)
    ix = np.arange(-k, k)
    gx, gy = np.meshgrid(ix, ix, indexing="ij")
    gx, gy = gx.ravel(), gy.ravel()
    x0, y0 = cx + gx * step, cy + gy * step
    x1, y1 = x0 + step, y0 + step
    z = np.full_like(x0, float(height))
    quads = np.stack([np.stack([x0, y0, z], 1), np.stack([x1, y0, z], 1),
                      np.stack([x1, y1, z], 1), np.stack([x0, y1, z], 1)], axis=1)
    col = np.where(((gx + gy) % 2 == 0)[:, None], C.GROUND_LIGHT, C.GROUND_DARK)
    return quads, col, step


def _clip_polygon(poly: np.ndarray, depth: np.ndarray, near: float):
    """Sutherland-Hodgman clip of a convex polygon (k, d) against depth >= near; the depth is
    carried as the last column of the result."""
    pts = np.concatenate([poly, depth[:, None]], axis=1)
    out = []
    k = len(pts)
    for a in range(k):
        p, q = pts[a], pts[(a + 1) % k]
        pin, qin = p[-1] >= near, q[-1] >= near
        if pin:
            out.append(p)
        if pin != qin:
            t = (near - p[-1]) / (q[-1] - p[-1])
            out.append(p + t * (q - p))
    return np.array(out) if len(out) >= 3 else None


def ground_screen_triangles(camera, width: int, height: int, center_xy, half: float, ground_z: float,
                            light_dir=(0.35, -0.45, 0.82), cells: int = GROUND_CELLS,
                            background=(C.BACKGROUND_BOTTOM, C.BACKGROUND_TOP), step: float | None = None):
    """The ground plane as screen-space triangles for ``canvas.triangles``: vertices (t*3, 2) in
    GGUI canvas coordinates ([0, 1], origin bottom-left), per-vertex colours (t*3, 3), float32.

    The plane is a lit checkerboard (Lambert term of ``light_dir`` on the +z normal, plus a
    fade into the background (bottom and top colours of its vertical gradient) towards its far
    edge, so it has no hard horizon),
    clipped at the camera's near side and projected with the camera maths of
    :mod:`tcement.render.camera`. Drawing it in 2D behind the 3D scene costs next to nothing,
    while a lit full-screen GGUI mesh costs tens of ms per light per frame on lavapipe.

    Tiles wholly in front of the near plane are computed together (each exactly as alone, so a
    moving camera can recompute the ground every frame); the few it cuts are clipped one by one.
    The triangles come tile by tile, in the order of :func:`ground_quads`."""
    from .camera import project  # local: camera imports nothing from here

    quads, col, step = ground_quads(center_xy, half, ground_z, cells, step)
    s, u, f = camera.basis()
    ld = np.asarray(light_dir, dtype=np.float64)
    ld = ld / np.linalg.norm(ld)
    lambert = 0.72 + 0.28 * max(float(ld[2]), 0.0)
    near = max(camera.near, 0.02 * camera.distance)
    center = np.asarray(center_xy)
    bg0, bg1 = np.asarray(background[0]), np.asarray(background[1])
    depth = (quads - camera.position) @ f  # (q, 4)
    front = np.all(depth >= near, axis=1)
    cut = ~front & np.any(depth >= near, axis=1)

    def shade(xyz, rgb, px, py):
        """Screen vertices and colours of polygons (..., k, 3) projected to (px, py)."""
        v = np.stack([px / width, 1.0 - py / height], axis=-1)
        # fade into the background at the far edge of the plane (by distance from its centre)
        r = np.max(np.abs(xyz[..., :2] - center), axis=-1) / half
        fade = np.clip((r - 0.55) / 0.45, 0.0, 1.0)[..., None]
        bg = bg0 * (1 - v[..., 1:2]) + bg1 * v[..., 1:2]
        return v, (1 - fade) * (lambert * rgb) + fade * bg

    def on_screen(px, py):
        return ~(np.all(px < 0, axis=-1) | np.all(px > width, axis=-1) | np.all(py < 0, axis=-1)
                 | np.all(py > height, axis=-1))

    fan = [0, 1, 2, 0, 2, 3]
    idx = np.nonzero(front)[0]
    xyz = quads[idx]
    rgb = np.broadcast_to(col[idx][:, None, :], xyz.shape)
    px, py, _ = project(xyz, camera, width, height)
    keep = on_screen(px, py)
    idx = idx[keep]
    v, c = shade(xyz[keep], rgb[keep], px[keep], py[keep])
    front_v, front_c = v[:, fan].reshape(-1, 2), c[:, fan].reshape(-1, 3)  # 6 vertices a tile
    polys = {}  # vertex count -> [(tile index, clipped polygon)] of the tiles the near plane cuts
    for k in np.nonzero(cut)[0]:
        # carry xyz + colour through the clip
        attrs = np.concatenate([quads[k], np.tile(col[k], (4, 1))], axis=1)
        poly = _clip_polygon(attrs, depth[k], near)
        if poly is not None:
            polys.setdefault(len(poly), []).append((int(k), poly))
    cut_pieces = []  # (tile index, vertices, colours)
    for nv, group in polys.items():
        poly = np.stack([g[1] for g in group])
        pxyz, prgb = poly[..., :3], poly[..., 3:6]
        ppx, ppy, _ = project(pxyz, camera, width, height)
        pv, pc = shade(pxyz, prgb, ppx, ppy)
        tri = [j for i in range(1, nv - 1) for j in (0, i, i + 1)]
        for (k, _), ok, gv, gc in zip(group, on_screen(ppx, ppy), pv, pc):
            if ok:
                cut_pieces.append((k, gv[tri], gc[tri]))
    cut_pieces.sort(key=lambda piece: piece[0])
    # merge in tile order: the front tiles' block split where the cut tiles come
    verts, cols, at = [], [], 0
    for k, pv, pc in cut_pieces:
        end = int(np.searchsorted(idx, k))
        verts += [front_v[6 * at:6 * end], pv]
        cols += [front_c[6 * at:6 * end], pc]
        at = end
    verts.append(front_v[6 * at:])
    cols.append(front_c[6 * at:])
    out_v, out_c = np.concatenate(verts), np.concatenate(cols)
    if not len(out_v):
        return np.zeros((0, 2), np.float32), np.zeros((0, 3), np.float32)
    return out_v.astype(np.float32), np.clip(out_c, 0, 1).astype(np.float32)
