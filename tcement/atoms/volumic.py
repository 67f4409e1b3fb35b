"""Volumic atoms ("blocks") of Luciani & Godard 1997, section 3.2, figure 2 (a)-(f).

Cubic family (cube, parallelepiped, lego): masses on a simple cubic grid of pitch one mesh
length, each pair of masses joined when it is a cell edge (length 1) or a cell body diagonal
(length sqrt 3). Edges plus body diagonals leave every cell with one self-stress and the whole
grid with three mechanisms; those are held by the prestress (edges in tension, diagonals in
compression, as in a tensegrity). The lego block is the parallelepiped laid on its side with
one "stud" mass above each top cell, the apex of a square pyramid of unit edges: these pyramids
brace the top face and, once stacked, sit in the square hollows of the next brick's bottom face.

Hexagonal family (hex_compact, hex_autopiled, hex_triple): hexagonal close packing, layers
A-B-A of a unit triangular lattice spaced sqrt(2/3) apart. Layer A is a hexagon and its centre
(7 masses), layer B the 3 hollows around the centre. Links join pairs at 1 (nearest
neighbours), sqrt 2 and sqrt(8/3) (a mass and the one straight above it two layers up), except
the unit triangle inside layer B. The auto-piled block adds a "key": a fourth layer B of 3
masses above the top hexagon, tied by its 3 unit links down. Blocks then pile as one hcp column:
the key of a block is the hollow layer between its top hexagon and the next block's bottom one.
The triple block puts three auto-piled blocks side by side, hexagon centres sqrt 3 apart, the
two hexagons of each junction sharing an edge (4 masses per junction).

Local frames: z up, the lowest masses at z = 0. Cubic atoms have their grid corner at the
origin (x, y, z >= 0); hexagonal atoms have the axis of their first hexagon on x = y = 0 and
their row along +y.
"""

from __future__ import annotations

from itertools import product

import numpy as np

from .base import Atom, make_atom, pairs_at_distances

__all__ = ["cube", "parallelepiped", "lego", "hex_compact", "hex_autopiled", "hex_triple",
           "DEFAULT_STIFFNESS", "DEFAULT_DAMPING", "DEFAULT_PRESTRESS", "HCP_LAYER",
           "LEGO_STUD_HEIGHT", "HEX_TRIPLE_PAPER_LINKS", "HEX_TRIPLE_LINK_NOTE"]

#: Default link stiffness (N/m): stiff for 1 cm mesh and 10 g masses (sqrt(k/m) ~ 450 rad/s).
DEFAULT_STIFFNESS = 2000.0
#: Default link damping (N*s/m): damping ratio ~0.1 on the slowest stretching modes of a 1 cm,
#: 10 g block, ~0.5 on the fastest.
DEFAULT_DAMPING = 1.0
#: Default prestress: the largest relative strain |L - L0| / L of a link.
DEFAULT_PRESTRESS = 0.01

#: Spacing of hcp layers, mesh units.
HCP_LAYER = float(np.sqrt(2.0 / 3.0))
#: Height of a lego stud above the top face, mesh units (the stud's 4 links have length 1).
LEGO_STUD_HEIGHT = float(1.0 / np.sqrt(2.0))

#: Link count the paper gives for the triple auto-piled hexagonal block.
HEX_TRIPLE_PAPER_LINKS = 191
#: Why our triple block has more links than the paper's.
HEX_TRIPLE_LINK_NOTE = (
    "The paper gives the triple auto-piled hexagonal block 52 masses, 191 links and 3 lengths but "
    "no drawing precise enough to recover its links. Three auto-piled blocks side by side, hexagon "
    "centres sqrt 3 apart and each junction sharing one hexagon edge in both A layers (8 masses "
    "shared), give exactly the 52 masses. Their links, merged (the union of the three blocks' 70 "
    "links with the 4 shared unit edges and the 4 shared vertical sqrt(8/3) links counted once), "
    "number 202 with the same 3 lengths 1, sqrt 2, sqrt(8/3); applying the block rule to the merged "
    "shape instead gives 206 (4 more sqrt 2 links across the junctions). A search over unions of "
    "the natural link groups (per layer pair and per length, with and without the key and "
    "junction links) finds 191 only by dropping whole groups that the single block keeps (its "
    "vertical sqrt(8/3) links, say), so no natural rule gives 191. We keep the 52 masses and 3 "
    "lengths with the merged rule: 202 links, 11 more than the paper."
)


def _defaults(stiffness, damping, prestress):
    return (DEFAULT_STIFFNESS if stiffness is None else stiffness,
            DEFAULT_DAMPING if damping is None else damping,
            DEFAULT_PRESTRESS if prestress is None else prestress)


def _tension_template(points, links) -> np.ndarray:
    """+1 (tension) on the mesh-length links, -1 (compression) on the longer ones."""
    p = np.asarray(points)
    L = np.linalg.norm(p[links[:, 0]] - p[links[:, 1]], axis=1)
    return np.where(L < 1.0 + 1e-9, 1.0, -1.0)


def _z_groups(points, tol=1e-9) -> dict:
    z = np.asarray(points)[:, 2]
    return {"bottom": np.flatnonzero(z < z.min() + tol), "top": np.flatnonzero(z > z.max() - tol)}


# --------------------------------------------------------------------------- cubic family
def _grid(nx: int, ny: int, nz: int) -> np.ndarray:
    return np.array(list(product(range(nx), range(ny), range(nz))), dtype=np.float64)


def _cubic_links(points) -> np.ndarray:
    return pairs_at_distances(points, [1.0, np.sqrt(3.0)])


def _cubic(name, shape, mesh, mass, stiffness, damping, prestress) -> Atom:
    k, z, ps = _defaults(stiffness, damping, prestress)
    pts = _grid(*shape)
    links = _cubic_links(pts)
    return make_atom(name, pts, links, mesh, mass, k, z, ps, _tension_template(pts, links), _z_groups(pts))


def cube(mesh: float = 0.01, mass: float = 0.01, stiffness: float | None = None,
         damping: float | None = None, prestress: float | None = None) -> Atom:
    """Cubic block: 8 masses, 16 links (12 edges + 4 body diagonals), 2 lengths (1, sqrt 3).

    mesh (m): edge length; mass (kg) per point; stiffness (N/m) and damping (N*s/m) per link;
    prestress: largest relative link strain (needed here: 3 mechanisms without it).
    """
    return _cubic("cube", (2, 2, 2), mesh, mass, stiffness, damping, prestress)


def parallelepiped(mesh: float = 0.01, mass: float = 0.01, stiffness: float | None = None,
                   damping: float | None = None, prestress: float | None = None) -> Atom:
    """Parallelepipedic block: 3 x 3 x 5 grid, 45 masses, 160 links (96 + 64), 2 lengths.

    Stands on its 3 x 3 end (long axis z). Parameters as for :func:`cube`.
    """
    return _cubic("parallelepiped", (3, 3, 5), mesh, mass, stiffness, damping, prestress)


def lego(mesh: float = 0.01, mass: float = 0.01, stiffness: float | None = None,
         damping: float | None = None, prestress: float | None = None) -> Atom:
    """"Lego" block: the parallelepiped lying on a 3 x 5 face (x 0..4, y 0..2, z 0..2) with 8
    studs above the 4 x 2 top cells, 53 masses, 192 links, 2 lengths (1, sqrt 3).

    Anchors: "bottom" (15), "top" (15), "studs" (8). Parameters as for :func:`cube`.
    """
    k, z, ps = _defaults(stiffness, damping, prestress)
    body = _grid(5, 3, 3)
    body_links = _cubic_links(body)
    top = {(int(p[0]), int(p[1])): i for i, p in enumerate(body) if p[2] == 2}
    studs, stud_links = [], []
    for cx, cy in product(range(4), range(2)):
        s = len(body) + len(studs)
        studs.append((cx + 0.5, cy + 0.5, 2.0 + LEGO_STUD_HEIGHT))
        for dx, dy in product((0, 1), (0, 1)):
            stud_links.append((top[(cx + dx, cy + dy)], s))
    pts = np.vstack([body, np.array(studs)])
    links = np.vstack([body_links, np.array(stud_links, dtype=np.int64)])
    order = np.lexsort((links[:, 1], links[:, 0]))
    links = links[order]
    anchors = {"bottom": np.flatnonzero(pts[:, 2] == 0.0), "top": np.flatnonzero(pts[:, 2] == 2.0),
               "studs": np.arange(len(body), len(pts))}
    return make_atom("lego", pts, links, mesh, mass, k, z, ps, _tension_template(pts, links), anchors)


# --------------------------------------------------------------------------- hexagonal family
_HEX = np.array([[0.0, 0.0]] + [[np.cos(a), np.sin(a)] for a in np.arange(6) * np.pi / 3])
# the three "up" triangle centroids around a lattice point: the B sites of the hcp stacking
_HOLLOWS = np.array([[0.5, np.sqrt(3) / 6], [-0.5, np.sqrt(3) / 6], [0.0, -np.sqrt(3) / 3]])
_HEX_LENGTHS = [1.0, np.sqrt(2.0), np.sqrt(8.0 / 3.0)]


def _layer(xy, z) -> np.ndarray:
    xy = np.asarray(xy, dtype=np.float64)
    return np.column_stack([xy, np.full(len(xy), z)])


def _hex_block_points(centre, keyed: bool):
    """Points (mesh units) and layer index of one hex block centred at ``centre`` (x, y)."""
    c = np.asarray(centre, dtype=np.float64)
    layers = [_layer(_HEX + c, 0.0), _layer(_HOLLOWS + c, HCP_LAYER), _layer(_HEX + c, 2 * HCP_LAYER)]
    if keyed:
        layers.append(_layer(_HOLLOWS + c, 3 * HCP_LAYER))
    pts = np.vstack(layers)
    role = np.concatenate([np.full(len(l), r) for r, l in enumerate(layers)])
    return pts, role


def _hex_block_links(pts, role) -> np.ndarray:
    """The hex rule: pairs at 1, sqrt 2, sqrt(8/3), no link inside layer B (role 1); key masses
    (role 3) keep only their unit links down to the top hexagon."""
    out = []
    for i, j in pairs_at_distances(pts, _HEX_LENGTHS):
        ri, rj = role[i], role[j]
        if ri == 1 and rj == 1:
            continue
        if ri == 3 or rj == 3:
            other = rj if ri == 3 else ri
            if other != 2 or abs(np.linalg.norm(pts[i] - pts[j]) - 1.0) > 1e-9:
                continue
        out.append((i, j))
    return np.array(out, dtype=np.int64)


def _hex_anchors(pts, role) -> dict:
    a = {"bottom": np.flatnonzero(role == 0), "middle": np.flatnonzero(role == 1),
         "top": np.flatnonzero(role == 2)}
    if np.any(role == 3):
        a["key"] = np.flatnonzero(role == 3)
    return a


def _hex_single(name, keyed, mesh, mass, stiffness, damping, prestress) -> Atom:
    k, z, ps = _defaults(stiffness, damping, prestress)
    pts, role = _hex_block_points((0.0, 0.0), keyed)
    links = _hex_block_links(pts, role)
    return make_atom(name, pts, links, mesh, mass, k, z, ps, _tension_template(pts, links),
                     _hex_anchors(pts, role))


def hex_compact(mesh: float = 0.01, mass: float = 0.01, stiffness: float | None = None,
                damping: float | None = None, prestress: float | None = None) -> Atom:
    """Hexagonal compact block: hcp layers A (7) - B (3) - A (7), 17 masses, 61 links
    (42 of length 1, 12 of sqrt 2, 7 of sqrt(8/3)). Anchors: "bottom", "middle", "top".
    Parameters as for :func:`cube`."""
    return _hex_single("hex_compact", False, mesh, mass, stiffness, damping, prestress)


def hex_autopiled(mesh: float = 0.01, mass: float = 0.01, stiffness: float | None = None,
                  damping: float | None = None, prestress: float | None = None) -> Atom:
    """Auto-piled hexagonal compact block: hex_compact plus a 3-mass key above the top hexagon,
    20 masses, 70 links, 3 lengths. Anchors: "bottom", "middle", "top", "key".
    Parameters as for :func:`cube`."""
    return _hex_single("hex_autopiled", True, mesh, mass, stiffness, damping, prestress)


#: Offset between neighbouring hexagon centres of the triple block (mesh units, along +y).
HEX_TRIPLE_STEP = np.array([0.0, np.sqrt(3.0)])


def hex_triple(mesh: float = 0.01, mass: float = 0.01, stiffness: float | None = None,
               damping: float | None = None, prestress: float | None = None) -> Atom:
    """Triple auto-piled hexagonal compact block: three auto-piled blocks in a row along +y,
    sharing one hexagon edge per junction and per A layer: 52 masses, 3 lengths, and 202 links
    (the paper says 191: see :data:`HEX_TRIPLE_LINK_NOTE`). Anchors: "bottom", "middle", "top",
    "key" (9 masses), "block0".."block2" (each block's 20 masses). Parameters as for :func:`cube`.
    """
    k, z, ps = _defaults(stiffness, damping, prestress)
    pts: list[np.ndarray] = []
    role: list[int] = []
    blocks: list[list[int]] = []
    link_set: set[tuple[int, int]] = set()
    for b in range(3):
        bp, br = _hex_block_points(HEX_TRIPLE_STEP * b, keyed=True)
        local = []
        for p, r in zip(bp, br):
            for q_idx, q in enumerate(pts):
                if np.linalg.norm(p - q) < 1e-9:
                    local.append(q_idx)
                    break
            else:
                pts.append(p)
                role.append(int(r))
                local.append(len(pts) - 1)
        blocks.append(local)
        for i, j in _hex_block_links(bp, br):
            a, c = sorted((local[i], local[j]))
            link_set.add((a, c))
    P = np.array(pts)
    R = np.array(role)
    links = np.array(sorted(link_set), dtype=np.int64)
    anchors = _hex_anchors(P, R)
    for b, local in enumerate(blocks):
        anchors[f"block{b}"] = np.array(local, dtype=np.int64)
    return make_atom("hex_triple", P, links, mesh, mass, k, z, ps, _tension_template(P, links), anchors)
