"""Any object from a triangle mesh: fill a mesh with atoms on the atom's own stacking lattice.

The atoms that tile space on a box lattice, so that copies side by side and on top of each other
nest exactly as :mod:`tcement.atoms.stacking` piles them (one mesh length between facing masses),
are the ones a mesh can be filled with:

========================  ====================================  ==============================
atom                      lattice pitch (mesh lengths, x y z)    cell volume owned by one atom
========================  ====================================  ==============================
cube                      2, 2, 2                                8 mesh^3
parallelepiped            3, 3, 5                                45 mesh^3
lego                      5, 3, 2 + sqrt 2 (studs in hollows)    about 51.2 mesh^3
lath                      6, 2, 1 (sheets face on face)          12 mesh^3
========================  ====================================  ==============================

The hexagonal blocks pile in hcp columns and walls but leave no box lattice to fill a volume with,
and the helix does not stack: both are refused.

Voxelizing (:func:`voxelize`): the lattice is laid in the mesh's own frame (after ``scale``), its
cells centred on the centre of the mesh's bounding box; a cell becomes an atom when its centre is
inside the mesh (``fill="solid"``), or inside and within ``thickness`` of the surface
(``fill="shell"``). A mesh that is not watertight has no inside: it can only be filled as a
shell, a wall of ``thickness`` centred on the surface (every cell whose centre is within
``thickness / 2`` of it), which is how the open vase of :func:`vase` is filled. The inside test
casts one vertical ray per lattice column and counts the crossings with an exact tie rule (a ray
through an edge or a vertex counts it once), so it is exact for any closed mesh whatever its
normals. Distances to the surface come from :func:`trimesh.proximity.closest_point`.

The atoms are then rotated with the mesh (``rotation``) and moved by ``position``: the object
keeps its lattice whatever its orientation. ``density`` (kg/m^3) sets every atom's masses so
that it weighs density x its cell volume.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["MeshError", "TILING_ATOMS", "lattice_pitch", "load_mesh", "shape", "vase", "sphere", "box",
           "voxelize", "Voxels", "add_mesh", "place", "MAX_LATTICE_CELLS", "SHAPES"]

#: Atoms a mesh can be filled with (they tile space on a box lattice).
TILING_ATOMS = ("cube", "parallelepiped", "lego", "lath")
#: Refuse a mesh whose bounding box holds more lattice cells than this (memory: a few bytes each).
MAX_LATTICE_CELLS = 20_000_000
#: File types read by trimesh that we accept.
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".gltf", ".glb", ".off")


class MeshError(ValueError):
    """A mesh that cannot be filled with atoms; ``str(err)`` is one line. ``field`` names the
    argument to change (file, fill, thickness, scale, atom, shape, density)."""

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field


# --------------------------------------------------------------------------- lattice
def lattice_pitch(atom) -> np.ndarray:
    """(3,) distance (m) between neighbouring atoms of the fill lattice along x, y, z: the atom's
    extent plus one mesh length across (facing masses one mesh apart), its stacking offset up."""
    from .atoms import stacking

    if atom.name not in TILING_ATOMS:
        raise MeshError(f"atom {atom.name!r} does not tile space on a box lattice; a mesh can be filled with "
                        + ", ".join(TILING_ATOMS), field="atom")
    ext = atom.positions.max(axis=0) - atom.positions.min(axis=0)
    pitch = ext + atom.mesh
    pitch[2] = float(stacking.stack_offset(atom)[2])
    return pitch


def _atom_centre(atom) -> np.ndarray:
    """Point of the atom's local frame that goes to a cell centre: its bounding-box centre (m)."""
    return 0.5 * (atom.positions.max(axis=0) + atom.positions.min(axis=0))


# --------------------------------------------------------------------------- meshes
def _trimesh():
    import trimesh

    return trimesh


def load_mesh(mesh):
    """A :class:`trimesh.Trimesh` from a file path (OBJ, STL, PLY, glTF/GLB, OFF) or a Trimesh."""
    trimesh = _trimesh()
    if isinstance(mesh, trimesh.Trimesh):
        m = mesh
        where = "the mesh"
    elif isinstance(mesh, (str, Path)):
        p = Path(mesh)
        where = str(p)
        if not p.exists():
            raise MeshError(f"{p}: no such mesh file", field="file")
        if not p.is_file():
            raise MeshError(f"{p}: not a file", field="file")
        if p.suffix.lower() not in MESH_SUFFIXES:
            raise MeshError(f"{p}: unknown mesh file type {p.suffix!r}; readable: "
                            + ", ".join(s[1:].upper() for s in MESH_SUFFIXES), field="file")
        try:
            m = trimesh.load(str(p), force="mesh")
        except Exception as e:  # trimesh raises many kinds of errors on bad files
            msg = " ".join(str(e).split()) or type(e).__name__
            raise MeshError(f"{p}: cannot read the mesh ({msg[:200]})", field="file") from None
        if not isinstance(m, trimesh.Trimesh):
            raise MeshError(f"{p}: holds no triangle mesh", field="file")
    else:
        raise MeshError(f"mesh must be a file path or a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(m.faces) == 0:
        raise MeshError(f"{where}: has no triangles", field="file")
    v = np.asarray(m.vertices, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        raise MeshError(f"{where}: has non-finite vertex coordinates", field="file")
    return m


def vase(height: float = 0.22, radius: float = 0.08, foot_radius: float = 0.05, neck_radius: float = 0.04,
         lip_radius: float = 0.055, sections: int = 48):
    """An open vase (m): the surface of revolution of a smooth outline about z, from the centre
    of its flat foot (z = 0) up to the lip (z = ``height``), mouth open (so not watertight:
    fill it as a shell). ``radius`` is the belly's (at 0.4 height), ``neck_radius`` the neck's
    (at 0.8 height); ``sections``: facets around."""
    from scipy.interpolate import PchipInterpolator

    trimesh = _trimesh()
    for v, nm in ((height, "height"), (radius, "radius"), (foot_radius, "foot_radius"),
                  (neck_radius, "neck_radius"), (lip_radius, "lip_radius")):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise MeshError(f"vase {nm} must be > 0 m, got {v!r}")
    if not (isinstance(sections, (int, np.integer)) and 8 <= sections <= 1024):
        raise MeshError(f"vase sections must be an integer in 8..1024, got {sections!r}")
    zk = np.array([0.0, 0.4, 0.8, 1.0]) * height
    rk = np.array([foot_radius, radius, neck_radius, lip_radius], dtype=np.float64)
    z = np.linspace(0.0, height, 41)
    r = PchipInterpolator(zk, rk)(z)
    foot = np.linspace(0.0, foot_radius, 6)[:-1]
    profile = np.vstack([np.column_stack([foot, np.zeros_like(foot)]), np.column_stack([r, z])])
    return trimesh.creation.revolve(profile, sections=int(sections))


def sphere(radius: float = 0.05, subdivisions: int = 3):
    """A closed icosphere of ``radius`` (m) centred on the origin (20 x 4^subdivisions facets)."""
    if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
        raise MeshError(f"sphere radius must be > 0 m, got {radius!r}")
    if not (isinstance(subdivisions, (int, np.integer)) and 0 <= subdivisions <= 6):
        raise MeshError(f"sphere subdivisions must be an integer in 0..6, got {subdivisions!r}")
    return _trimesh().creation.icosphere(subdivisions=int(subdivisions), radius=float(radius))


def box(extents=(0.1, 0.1, 0.1)):
    """A closed box of ``extents`` (x, y, z sides, m) centred on the origin."""
    e = np.asarray(extents, dtype=np.float64).reshape(-1)
    if e.shape != (3,) or not np.all(np.isfinite(e)) or np.any(e <= 0):
        raise MeshError(f"box extents must be 3 sides > 0 m, got {extents!r}")
    return _trimesh().creation.box(extents=e)


#: Shapes made by code, by name (each a function of keyword parameters, lengths in m).
SHAPES = {"vase": vase, "sphere": sphere, "box": box}


def shape(name: str, **params):
    """The shape ``name`` (vase, sphere, box) made with ``params``."""
    if name not in SHAPES:
        raise MeshError(f"unknown shape {name!r}; shapes: {', '.join(SHAPES)}", field="shape")
    return SHAPES[name](**params)


# --------------------------------------------------------------------------- inside test
def _owned(dx, dy):
    """Tie rule for a point exactly on an edge (dx, dy) of a counter-clockwise triangle: the edge
    owns it for one direction and not for the opposite one, so two triangles sharing an edge
    count the point once."""
    return (dy > 0) | ((dy == 0) & (dx < 0))


def _orient(p, q, x, y):
    """Twice the signed area of (p, q, point); exactly antisymmetric in p, q."""
    return (p[..., 0] - x) * (q[..., 1] - y) - (p[..., 1] - y) * (q[..., 0] - x)


def inside_lattice(vertices, faces, xs, ys, zs) -> np.ndarray:
    """(nx, ny, nz) bool: is lattice point (xs[i], ys[j], zs[k]) inside the closed triangle mesh?

    One ray up per column (x, y); a point is inside when the ray crosses the surface an odd
    number of times above it. Triangles are projected on the xy plane and made counter-clockwise;
    a column on an edge or a vertex belongs to the triangle that owns it by :func:`_owned`, the
    same rule for every triangle, so crossings are counted exactly once. Crossings exactly at a
    point's height count as below it. Independent of the face orientation (parity)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    xs, ys, zs = (np.asarray(a, dtype=np.float64) for a in (xs, ys, zs))
    nx, ny, nz = len(xs), len(ys), len(zs)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    keep = area2 != 0  # triangles seen edge-on from above cross no vertical line
    a, b, c, area2 = a[keep], b[keep], c[keep], area2[keep]
    neg = area2 < 0
    b, c = np.where(neg[:, None], c, b), np.where(neg[:, None], b, c)
    lo = np.minimum(np.minimum(a, b), c)
    hi = np.maximum(np.maximum(a, b), c)
    i0 = np.searchsorted(xs, lo[:, 0], side="left")
    i1 = np.searchsorted(xs, hi[:, 0], side="right")
    j0 = np.searchsorted(ys, lo[:, 1], side="left")
    j1 = np.searchsorted(ys, hi[:, 1], side="right")
    ni = np.maximum(i1 - i0, 0)
    nj = np.maximum(j1 - j0, 0)
    count = ni * nj
    hits = np.zeros(nx * ny * (nz + 1), dtype=np.int64)
    # triangles in chunks of about 2 M candidate columns
    order = np.flatnonzero(count)
    csum = np.cumsum(count[order])
    start = 0
    while start < len(order):
        stop = int(np.searchsorted(csum, (csum[start - 1] if start else 0) + 2_000_000, side="right"))
        stop = max(stop, start + 1)
        t = order[start:stop]
        start = stop
        cnt = count[t]
        tt = np.repeat(t, cnt)
        local = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ii = i0[tt] + local // nj[tt]
        jj = j0[tt] + local % nj[tt]
        x, y = xs[ii], ys[jj]
        A, B, C = a[tt], b[tt], c[tt]
        e_ab = _orient(A, B, x, y)  # weight of C
        e_bc = _orient(B, C, x, y)  # weight of A
        e_ca = _orient(C, A, x, y)  # weight of B
        ins = np.ones(len(tt), dtype=bool)
        for e, P, Q in ((e_ab, A, B), (e_bc, B, C), (e_ca, C, A)):
            ins &= (e > 0) | ((e == 0) & _owned(Q[:, 0] - P[:, 0], Q[:, 1] - P[:, 1]))
        if not ins.any():
            continue
        s = (e_ab + e_bc + e_ca)[ins]
        zc = (e_bc[ins] * A[ins, 2] + e_ca[ins] * B[ins, 2] + e_ab[ins] * C[ins, 2]) / s
        col = ii[ins] * ny + jj[ins]
        k = np.searchsorted(zs, zc, side="left")  # points strictly below the crossing: 0..k-1
        hits += np.bincount(col * (nz + 1) + k, minlength=len(hits))
    h = hits.reshape(nx * ny, nz + 1)
    above = np.cumsum(h[:, ::-1], axis=1)[:, ::-1][:, 1:]  # crossings above point k
    return (above % 2 == 1).reshape(nx, ny, nz)


def surface_distance(mesh, points, chunk: int = 20000) -> np.ndarray:
    """Distance (m) from each point to the mesh's surface (exact, trimesh + rtree)."""
    from trimesh.proximity import closest_point

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.empty(len(p))
    for s in range(0, len(p), chunk):
        out[s:s + chunk] = closest_point(mesh, p[s:s + chunk])[1]
    return out


def _near_surface(vertices, faces, xs, ys, zs, reach: float) -> np.ndarray:
    """(nx, ny, nz) bool: lattice points within ``reach`` (m) of some triangle's bounding box (a
    superset of those within ``reach`` of the surface)."""
    v = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    lo = v.min(axis=1) - reach
    hi = v.max(axis=1) + reach
    mark = np.zeros((len(xs), len(ys), len(zs)), dtype=bool)
    idx = []
    for d, g in enumerate((xs, ys, zs)):
        idx.append((np.searchsorted(g, lo[:, d], side="left"), np.searchsorted(g, hi[:, d], side="right")))
    for t in range(len(v)):
        mark[idx[0][0][t]:idx[0][1][t], idx[1][0][t]:idx[1][1][t], idx[2][0][t]:idx[2][1][t]] = True
    return mark


def _surface_samples(vertices, faces, spacing: float, limit: int = 2_000_000) -> np.ndarray:
    """Points on the triangles, on a barycentric grid at most about ``spacing`` (m) apart along
    each edge (coarser if that would exceed ``limit`` points), vertices included."""
    v = np.asarray(vertices, dtype=np.float64)
    tri = v[np.asarray(faces, dtype=np.int64)]
    edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    for _ in range(20):
        n = np.maximum(1, np.ceil(edge / spacing)).astype(np.int64)
        if int(((n + 1) * (n + 2) // 2).sum()) <= limit:
            break
        spacing *= 2.0
    out = [v]
    for k in np.unique(n):
        t = tri[n == k]
        i, j = np.array([(i, j) for i in range(k + 1) for j in range(k + 1 - i)], dtype=np.float64).T / k
        out.append((t[:, None, 0] * (1 - i - j)[None, :, None] + t[:, None, 1] * i[None, :, None]
                    + t[:, None, 2] * j[None, :, None]).reshape(-1, 3))
    return np.vstack(out)


# --------------------------------------------------------------------------- voxelize
class Voxels:
    """The result of :func:`voxelize`: ``centres`` (n, 3) m of the filled cells in the scaled mesh
    frame, in lexicographic order of ``index`` (n, 3), their integer lattice coordinates (x, y, z);
    ``pitch`` (3,) m, ``cell_volume`` m^3 (one atom's share of space), ``watertight``."""

    def __init__(self, centres, index, pitch, watertight):
        self.centres = centres
        self.index = index
        self.pitch = pitch
        self.cell_volume = float(np.prod(pitch))
        self.watertight = watertight

    @property
    def count(self) -> int:
        return int(len(self.centres))


def _scale3(scale) -> np.ndarray:
    s = np.asarray(scale, dtype=np.float64).reshape(-1) if not isinstance(scale, bool) else np.zeros(0)
    if s.shape == (1,):
        s = np.repeat(s, 3)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise MeshError(f"scale must be a number > 0 or 3 of them, got {scale!r}", field="scale")
    return s


def voxelize(mesh, atom, scale=1.0, fill: str = "solid", thickness: float | None = None,
             label: str | None = None, max_atoms: int | None = None) -> Voxels:
    """The lattice cells of ``atom`` (see :func:`lattice_pitch`) that fill ``mesh`` scaled by
    ``scale`` (a factor or x, y, z factors; mesh units to m). ``fill``: "solid" (cell centre
    inside) or "shell" (inside and within ``thickness`` m of the surface; for a mesh that is not
    watertight, within ``thickness / 2`` of it on either side). MeshError for what cannot be
    filled (the message says why and what to change; ``label`` names the mesh in it), also when
    it would give more than ``max_atoms`` atoms (refused before the costly distances if it can)."""
    m = load_mesh(mesh)
    where = label or ("the mesh" if not isinstance(mesh, (str, Path)) else str(mesh))
    if fill not in ("solid", "shell"):
        raise MeshError(f"fill must be 'solid' or 'shell', got {fill!r}", field="fill")
    if fill == "shell":
        if thickness is None or isinstance(thickness, bool):
            raise MeshError("fill 'shell' needs a thickness (m)", field="thickness")
        thickness = float(thickness)
        if not (math.isfinite(thickness) and thickness > 0):
            raise MeshError(f"thickness must be > 0 m, got {thickness!r}", field="thickness")
    elif thickness is not None:
        raise MeshError("thickness is for fill 'shell' only", field="thickness")
    s = _scale3(scale)
    pitch = lattice_pitch(atom)
    watertight = bool(m.is_watertight)
    if fill == "solid" and not watertight:
        raise MeshError(f"{where} is not watertight (it has holes or open edges), so it has no inside to fill "
                        "solid; use fill 'shell' with a thickness (a wall around its surface)", field="fill")
    verts = np.asarray(m.vertices, dtype=np.float64) * s
    faces = np.asarray(m.faces, dtype=np.int64)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    pad = 0.5 * thickness if (fill == "shell" and not watertight) else 0.0
    lo, hi = lo - pad, hi + pad
    ext = hi - lo
    n = np.maximum(1, np.ceil(ext / pitch - 1e-9)).astype(np.int64)
    total = int(np.prod(n.astype(object)))
    if total > MAX_LATTICE_CELLS:
        raise MeshError(f"{where}: its bounding box ({', '.join(f'{e:.4g}' for e in ext)} m) holds {total} lattice "
                        f"cells of {atom.name} atoms (pitch {', '.join(f'{p:.4g}' for p in pitch)} m), more than "
                        f"{MAX_LATTICE_CELLS}; use a smaller scale or a larger atom mesh", field="scale")
    centre = 0.5 * (lo + hi)
    axes = [centre[d] + (np.arange(n[d]) - 0.5 * (n[d] - 1)) * pitch[d] for d in range(3)]
    def too_many(count, at_least):
        if max_atoms is not None and count > max_atoms:
            raise MeshError(f"{where} fills {'at least ' if at_least else ''}{count} {atom.name} atoms (pitch "
                            f"{', '.join(f'{p:.4g}' for p in pitch)} m), more than the {max_atoms} allowed here; "
                            "use a smaller scale or a larger atom mesh", field="atoms")

    inside = inside_lattice(verts, faces, *axes) if watertight else None
    if fill == "solid":
        too_many(int(inside.sum()), False)
        keep = inside
    else:
        reach = thickness if watertight else 0.5 * thickness
        cand = _near_surface(verts, faces, *axes, reach)
        if watertight:
            cand &= inside
        idx = np.argwhere(cand)
        pts = np.column_stack([axes[d][idx[:, d]] for d in range(3)])
        if max_atoms is not None and len(idx) > max_atoms:
            # points on the surface are no nearer than the surface: cells this close to a sample
            # are surely in the shell, a lower bound found before the exact distances
            from scipy.spatial import cKDTree

            tree = cKDTree(np.unique(_surface_samples(verts, faces, min(pitch) / 2), axis=0))
            sure = 0
            for c in range(0, len(pts), 20000):  # stop as soon as the bound is over
                sure += int(np.isfinite(tree.query(pts[c:c + 20000], distance_upper_bound=reach)[0]).sum())
                too_many(sure, True)
        keep = np.zeros(cand.shape, dtype=bool)
        if len(idx):
            d = surface_distance(_trimesh().Trimesh(verts, faces, process=False), pts)
            keep[tuple(idx[d <= reach].T)] = True
        too_many(int(keep.sum()), False)
    idx = np.argwhere(keep)  # lexicographic (x, y, z): deterministic order
    centres = np.column_stack([axes[d][idx[:, d]] for d in range(3)]) if len(idx) else np.zeros((0, 3))
    if not len(idx):
        raise MeshError(f"{where} gives no atom: no {atom.name} lattice cell (pitch "
                        f"{', '.join(f'{p:.4g}' for p in pitch)} m) has its centre "
                        + ("inside it" if fill == "solid" else "in its shell")
                        + f" (its size is {', '.join(f'{e:.4g}' for e in ext)} m); use a larger scale"
                        + (" or thickness" if fill == "shell" else "") + " or a smaller atom mesh", field="scale")
    return Voxels(centres, idx.astype(np.int64), pitch, watertight)


# --------------------------------------------------------------------------- placing
def add_mesh(builder, mesh, atom, position=(0.0, 0.0, 0.0), rotation=None, scale=1.0, fill="solid",
             thickness=None, density=None, fixed=False) -> np.ndarray:
    """Fill ``mesh`` with copies of ``atom`` (see :func:`voxelize`) and place them in ``builder``
    (see :func:`place`). Returns the new atom ids (int64 array, lattice order)."""
    density = _density(density)
    vox = voxelize(mesh, atom, scale=scale, fill=fill, thickness=thickness)
    return place(builder, vox, atom, position=position, rotation=rotation, density=density, fixed=fixed)


def _density(density):
    if density is None:
        return None
    if isinstance(density, bool):
        raise MeshError(f"density must be a number > 0 kg/m^3, got {density!r}", field="density")
    try:
        d = float(density)
    except (TypeError, ValueError):
        raise MeshError(f"density must be a number > 0 kg/m^3, got {density!r}", field="density") from None
    if not (math.isfinite(d) and d > 0):
        raise MeshError(f"density must be > 0 kg/m^3, got {density!r}", field="density")
    return d


def place(builder, vox: Voxels, atom, position=(0.0, 0.0, 0.0), rotation=None, density=None,
          fixed=False) -> np.ndarray:
    """Put one copy of ``atom`` (upright in the mesh frame) at every cell of ``vox``, rotate the
    whole by ``rotation`` (3x3 matrix or rotation vector, rad) about the mesh's origin and move it
    by ``position`` (m). ``density`` (kg/m^3): each atom weighs density x its cell volume (its
    masses keep their proportions); None keeps the atom's masses. ``fixed``: every mass held
    fixed. The same masses and links as ``builder.add_atom`` once per cell, added in bulk.
    Returns the new atom ids (int64 array)."""
    from . import links as L
    from .transforms import as_vec3, rotation_matrix

    R = rotation_matrix(rotation)
    pos = as_vec3(position, "position", "m")
    density = _density(density)
    n_at, n_m = vox.count, atom.n_masses
    local = atom.positions - _atom_centre(atom)  # (m, 3) about the cell centre
    body = (vox.centres[:, None, :] + local[None, :, :]).reshape(-1, 3)
    world = body @ R.T + pos
    if density is None:
        masses = np.tile(atom.masses, n_at)
    else:
        masses = np.tile(atom.masses * (density * vox.cell_volume / atom.total_mass), n_at)
    ids_atoms = np.array([builder.new_atom_id(atom.name) for _ in range(n_at)], dtype=np.int64)
    mass_ids = builder.add_masses(world, masses, fixed=np.full(len(world), bool(fixed)),
                                  atom=np.repeat(ids_atoms, n_m))
    base = mass_ids.reshape(n_at, n_m)[:, :1]  # first mass id of each atom
    pairs = (base[:, :, None] + atom.links[None, :, :]).reshape(-1, 2)
    builder.add_links(pairs, L.ViscoElastic(stiffness=np.tile(atom.stiffness, n_at),
                                            damping=np.tile(atom.damping, n_at)),
                      rest_lengths=np.tile(atom.rest_lengths, n_at))
    return ids_atoms
