"""The stability bound (stability.py): a time step at 0.95 of the bound stays stable and one at
1.05 is refused before any step."""

import numpy as np
import pytest

import tcement as tc


def stiff_network():
    """The stiffest test network: stiffness spread over four decades, light and heavy masses,
    damping, and masses tied to fixed supports."""
    rng = np.random.default_rng(21)
    b = tc.SceneBuilder(gravity=(0, 0, -9.81))
    n = 60
    x = rng.uniform(-0.5, 0.5, (n, 3))
    fx = np.zeros(n, bool)
    fx[:4] = True
    b.add_masses(x, 10 ** rng.uniform(-3, 0, n), fixed=fx)
    pairs = set()
    while len(pairs) < 300:
        i, j = rng.integers(0, n, 2)
        if i != j:
            pairs.add((min(i, j), max(i, j)))
    pairs = np.array(sorted(pairs))
    b.add_links(pairs, tc.ViscoElastic(stiffness=10 ** rng.uniform(1, 5, len(pairs)),
                                       damping=10 ** rng.uniform(-3, 0, len(pairs))))
    b.set_positions(np.arange(n), x + rng.normal(0, 0.01, x.shape) * (~fx)[:, None])
    return b


def test_bound_at_095_is_stable_and_105_refused():
    b = stiff_network()
    probe = b.finalize(dt=1e-9, precision="f64")
    bound = probe.max_stable_dt()
    probe.close()
    with pytest.raises(tc.UnstableTimeStep, match="limiting mass"):
        b.finalize(dt=1.05 * bound, precision="f64")
    sim = b.finalize(dt=0.95 * bound, precision="f64")
    sim.step(100_000)
    x = sim.positions()
    assert np.all(np.isfinite(x))
    assert np.max(np.abs(x)) < 5.0
