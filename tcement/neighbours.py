"""Pairs of points closer than a distance, found on a uniform grid in numpy (no Python loop over
points or pairs, and no scipy: importing ``scipy.spatial`` costs a run a third of a second of CPU).

The points are binned into cubic cells at least the distance wide (wider only when a tiny
distance over a wide scene would need more than 2^20 cells along an axis), so every pair within
the distance lies in one cell or in two neighbouring cells. Each cell is paired with itself and
with 13 of its 26 neighbours (one of each opposite pair), every candidate pair of points is
generated with ``repeat``/``cumsum`` arithmetic, and the exact test is ``|x_i - x_j|^2 <= d^2``.
The work is proportional to the number of candidate pairs, as for a KD-tree query; when widened
cells would hold too many (a point flown far from the others), scipy's KD-tree answers instead.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pairs_within"]

# (0, 0, 0) and the 13 neighbour offsets that come after it in lexicographic order
_OFFSETS = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                     if (dx, dy, dz) >= (0, 0, 0)], dtype=np.int64)
#: Most cells along one axis: three of them fit one int64 cell key.
_MAX_CELLS = 2 ** 20
#: Candidate pairs beyond which (and beyond 64 per point) a KD-tree is used instead: only when
#: a point far from the others widened the cells (scipy is imported then, not before).
_MAX_CANDIDATES = 4_000_000


def _blocks(sa: np.ndarray, ca: np.ndarray, sb: np.ndarray, cb: np.ndarray):
    """Every (i, j) with i in rows sa[k]:sa[k]+ca[k] and j in sb[k]:sb[k]+cb[k] of the sorted
    points, as two index arrays."""
    sizes = ca * cb
    total = int(sizes.sum())
    if total == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    block = np.repeat(np.arange(len(sizes)), sizes)
    first = np.cumsum(sizes) - sizes
    t = np.arange(total, dtype=np.int64) - first[block]
    i = sa[block] + t // cb[block]
    j = sb[block] + t % cb[block]
    return i, j


def pairs_within(positions, distance: float) -> np.ndarray:
    """All pairs (i < j) of points at most ``distance`` apart (same units), sorted by (i, j),
    as an int64 (P, 2) array."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    n = len(x)
    r = float(distance)
    if n < 2 or not np.isfinite(r) or r < 0 or not np.all(np.isfinite(x)):
        return np.zeros((0, 2), np.int64)
    lo = x.min(axis=0)
    span = float((x.max(axis=0) - lo).max())
    cell = max(r, span / (_MAX_CELLS - 3), np.finfo(np.float64).tiny)
    c = np.minimum(np.floor((x - lo) / cell).astype(np.int64), _MAX_CELLS - 3) + 1  # a free layer of cells around
    dims = c.max(axis=0) + 2
    stride = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    key = c @ stride
    order = np.argsort(key, kind="stable")
    ks = key[order]
    cells, start, count = np.unique(ks, return_index=True, return_counts=True)
    blocks = []  # (cells a, neighbour cells b, same cell?) for each offset
    for off in _OFFSETS:
        if not off.any():
            a = np.nonzero(count > 1)[0]
            blocks.append((a, a, True))
            continue
        want = cells + int(off @ stride)
        pos = np.minimum(np.searchsorted(cells, want), len(cells) - 1)
        a = np.nonzero(cells[pos] == want)[0]
        blocks.append((a, pos[a], False))
    candidates = sum(int(np.sum(count[a] * count[b])) for a, b, _ in blocks)
    if candidates > max(_MAX_CANDIDATES, 64 * n):
        # the cells were widened for a far-flung point and now hold too many: a KD-tree instead
        return _pairs_by_tree(x, r)
    out_i, out_j = [], []
    for a, b, same in blocks:
        if not len(a):
            continue
        i, j = _blocks(start[a], count[a], start[b], count[b])
        if same:
            keep = i < j
            i, j = i[keep], j[keep]
        pi, pj = order[i], order[j]
        d = x[pi] - x[pj]
        hit = np.einsum("ij,ij->i", d, d) <= r * r
        out_i.append(pi[hit])
        out_j.append(pj[hit])
    if not out_i:
        return np.zeros((0, 2), np.int64)
    p = np.column_stack([np.concatenate(out_i), np.concatenate(out_j)])
    p.sort(axis=1)
    return p[np.lexsort((p[:, 1], p[:, 0]))]


def _pairs_by_tree(x: np.ndarray, r: float) -> np.ndarray:
    from scipy.spatial import cKDTree

    p = cKDTree(x).query_pairs(r, output_type="ndarray").astype(np.int64)
    if p.size == 0:
        return np.zeros((0, 2), np.int64)
    p.sort(axis=1)
    return p[np.lexsort((p[:, 1], p[:, 0]))]
