"""The contact grid's growth on a cell overflow, through the public API."""

import numpy as np

import tcement as tc


def test_a_cell_overflow_grows_the_grid_once_to_what_it_needs():
    """12 masses of different atoms in one grid cell with room for 8: one growth (to 16) and
    every contact kept. (The neighbour lists of a grown grid had no room at all below 32 per
    cell, which forced a second growth and recompile.)"""
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    grid = np.array([[i, j, k] for i in range(2) for j in range(2) for k in range(3)], float)
    b.add_masses(0.05 + 0.003 * grid, 0.01)  # 3 mm apart, all within one 18 mm cell
    b.enable_collisions(tc.Buffer(stiffness=1.0, threshold=0.012), cell_capacity=8)
    sim = b.finalize(dt=1e-4, precision="f64", steps_per_launch=1)
    x0 = sim.positions()
    sim.step(1)
    assert sim.stats()["grid_growths"] == 1
    # every pair touches (at most 7.4 mm apart, range 12 mm): the first step's push, k (2r - d)
    d = x0[:, None] - x0[None]
    dist = np.linalg.norm(d, axis=2)
    np.fill_diagonal(dist, 1.0)
    f = np.sum(np.where(dist[..., None] < 0.012, (0.012 - dist)[..., None] * d / dist[..., None], 0.0), axis=1)
    np.testing.assert_allclose(sim.positions(), x0 + sim.dt ** 2 * f / 0.01, rtol=0, atol=1e-15)
    sim.close()
