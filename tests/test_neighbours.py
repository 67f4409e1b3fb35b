"""tcement.neighbours.pairs_within (the cement's contacts, the coincidence check and the contact
energy use it) gives exactly the pairs of scipy's KD-tree query, in the same order."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tcement.neighbours import pairs_within


def _tree(x, r):
    p = cKDTree(x).query_pairs(r, output_type="ndarray").astype(np.int64)
    if p.size == 0:
        return np.zeros((0, 2), np.int64)
    p.sort(axis=1)
    return p[np.lexsort((p[:, 1], p[:, 0]))]


@pytest.mark.parametrize("n, r", [(2, 0.5), (300, 0.1), (2000, 0.05), (400, 0.0), (60, 10.0), (2000, 1e-9)])
def test_random_clouds_with_coincident_points(n, r):
    rng = np.random.default_rng(n)
    x = rng.random((n, 3))
    x[: n // 10] = x[0]  # a heap of coincident points
    x[-1] = x[-2] + 0.5 * r  # a pair just inside the distance
    got = pairs_within(x, r)
    assert got.dtype == np.int64 and got.shape[1] == 2
    assert np.array_equal(got, _tree(x, r))


@pytest.mark.parametrize("r", [0.02, 0.021, 0.02 * 2 ** 0.5, 0.035])
def test_a_lattice_at_its_exact_distances(r):
    g = np.stack(np.meshgrid(*[np.arange(9) * 0.02] * 3, indexing="ij"), -1).reshape(-1, 3)
    assert np.array_equal(pairs_within(g, r), _tree(g, r))


def test_a_point_flown_far_away_and_empty_inputs():
    rng = np.random.default_rng(3)
    x = rng.random((3000, 3)) * 0.5
    x[0] = (9e5, 0.0, 0.0)  # the cells widen; the answer stays the tree's
    assert np.array_equal(pairs_within(x, 0.01), _tree(x, 0.01))
    assert pairs_within(np.zeros((1, 3)), 1.0).shape == (0, 2)
    assert pairs_within(np.zeros((0, 3)), 1.0).shape == (0, 2)
