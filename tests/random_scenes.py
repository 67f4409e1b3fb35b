"""Random scenes shared by the kernel and integrator tests (not a test file: imported by them)."""

import numpy as np


def random_masses_and_pairs(b, rng, n, nl, mass=(0.05, 0.2), fixed=0):
    """Add ``n`` masses to builder ``b`` at uniform positions in the cube of side 1 m around the
    origin, of uniform masses in ``mass`` (kg), the first ``fixed`` of them fixed; return their
    positions (n, 3) and ``nl`` distinct pairs (i < j), sorted, to link them."""
    x = rng.uniform(-0.5, 0.5, (n, 3))
    fx = np.zeros(n, bool)
    fx[:fixed] = True
    b.add_masses(x, rng.uniform(*mass, n), fixed=fx)
    pairs = set()
    while len(pairs) < nl:
        i, j = rng.integers(0, n, 2)
        if i != j:
            pairs.add((min(i, j), max(i, j)))
    return x, np.array(sorted(pairs))
