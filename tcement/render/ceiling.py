"""Where a scene's hidden supports are, for drawing them as a faint slab (numpy only).

The paper's columns hang from an invisible ceiling block: fixed masses cemented to the top of the
column and not drawn. Left out of the picture, the column seems to float; so each hidden support
atom (every hidden mass but the ground's) is drawn as a pale box: its masses' bounding box,
widened horizontally by :data:`WIDEN` of its width on each side so that it reads as a ceiling.
A support is an atom whose masses are all hidden and fixed; hidden mobile masses stay unseen.
"""

from __future__ import annotations

import numpy as np

#: Horizontal widening of a slab on each side, as a fraction of its support block's width.
WIDEN = 0.5
#: The slab's colour (linear RGB): a pale grey-blue just darker than the background's top.
SLAB_COLOR = np.array([0.74, 0.76, 0.80])


def hidden_support_atoms(builder, n: int) -> dict:
    """atom id -> its mass indices, for every atom whose masses are hidden and fixed (a hidden
    support), the ground's mass apart."""
    if builder is None:
        return {}
    hidden = np.zeros(n, dtype=bool)
    for h in getattr(builder, "hidden_masses", None) or []:
        h = np.asarray(h, dtype=np.int64).reshape(-1)
        hidden[h[(h >= 0) & (h < n)]] = True
    g = getattr(builder, "ground", None)
    gm = getattr(g, "mass_id", None) if g is not None else None
    if gm is not None and 0 <= int(gm) < n:
        hidden[int(gm)] = False
    if not hidden.any():
        return {}
    atom = np.asarray(builder.atom_ids(), dtype=np.int64)
    fixed = np.asarray(builder.fixed(), dtype=bool)
    if atom.shape != (n,) or fixed.shape != (n,):
        return {}
    out = {}
    for a in np.unique(atom[hidden]):
        mine = atom == a
        if np.all(hidden[mine] & fixed[mine]):
            out[int(a)] = np.nonzero(mine)[0]
    return out


def slab_boxes(builder, positions) -> list:
    """[(lo, hi)] m: the slab of each hidden support atom at ``positions`` (N, 3)."""
    x = np.asarray(positions, dtype=np.float64)
    out = []
    for idx in hidden_support_atoms(builder, len(x)).values():
        lo, hi = x[idx].min(axis=0), x[idx].max(axis=0)
        w = WIDEN * float(max(hi[0] - lo[0], hi[1] - lo[1]))
        out.append((lo - [w, w, 0.0], hi + [w, w, 0.0]))
    return out


def box_corners(lo, hi) -> np.ndarray:
    """(8, 3) corners of the box [lo, hi]."""
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])],
                    dtype=np.float64)


#: The 12 outward triangles of a box over :func:`box_corners` (index = 4 ix + 2 iy + iz).
BOX_TRIANGLES = np.array([
    [0, 1, 3], [0, 3, 2],  # x = lo
    [4, 6, 7], [4, 7, 5],  # x = hi
    [0, 4, 5], [0, 5, 1],  # y = lo
    [2, 3, 7], [2, 7, 6],  # y = hi
    [0, 2, 6], [0, 6, 4],  # z = lo
    [1, 5, 7], [1, 7, 3],  # z = hi
], dtype=np.int64)


#: Brightness of each face of a slab (x = lo, x = hi, y = lo, y = hi, bottom, top): the slab is
#: shaded by these, not by the scene's light (its normals all point up), so it stays faint.
FACE_SHADE = np.array([0.90, 0.94, 0.92, 0.96, 0.86, 1.0])


def slab_mesh(builder, positions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every slab as triangles: vertices (t*3, 3), normals (t*3, 3; all +z) and colours (t*3, 3),
    float32 (empty when the scene has no hidden support)."""
    verts, cols = [], []
    for lo, hi in slab_boxes(builder, positions):
        verts.append(box_corners(lo, hi)[BOX_TRIANGLES].reshape(-1, 3))
        cols.append(np.repeat(FACE_SHADE, 6)[:, None] * SLAB_COLOR)
    if not verts:
        e = np.zeros((0, 3), np.float32)
        return e, e, e
    v = np.concatenate(verts).astype(np.float32)
    n = np.tile(np.array([0.0, 0.0, 1.0], np.float32), (len(v), 1))
    return v, n, np.concatenate(cols).astype(np.float32)
