"""Synthetic cubic lattices (numpy only): the benchmark reference networks."""

from __future__ import annotations

import numpy as np


def cubic_lattice(nx: int, ny: int, nz: int, spacing: float = 0.01, diagonals: bool = True):
    """Points of an nx*ny*nz cubic grid (m) and its links: the axis neighbours and, with
    ``diagonals``, the 4 body diagonals of every cell. 10x10x16 gives 1,600 masses and
    9,240 links; 40x40x40 gives 64,000 and 424,476."""
    idx = np.arange(nx * ny * nz).reshape(nx, ny, nz)
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1)
    pos = g.reshape(-1, 3).astype(np.float64) * spacing
    pairs = [
        np.stack([idx[:-1, :, :].ravel(), idx[1:, :, :].ravel()], 1),
        np.stack([idx[:, :-1, :].ravel(), idx[:, 1:, :].ravel()], 1),
        np.stack([idx[:, :, :-1].ravel(), idx[:, :, 1:].ravel()], 1),
    ]
    if diagonals:
        pairs += [
            np.stack([idx[:-1, :-1, :-1].ravel(), idx[1:, 1:, 1:].ravel()], 1),
            np.stack([idx[1:, :-1, :-1].ravel(), idx[:-1, 1:, 1:].ravel()], 1),
            np.stack([idx[:-1, 1:, :-1].ravel(), idx[1:, :-1, 1:].ravel()], 1),
            np.stack([idx[:-1, :-1, 1:].ravel(), idx[1:, 1:, :-1].ravel()], 1),
        ]
    pairs = np.concatenate(pairs).astype(np.int64)
    pairs.sort(axis=1)
    return pos, pairs
