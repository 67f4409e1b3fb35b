"""The contacts on the host (tcement/environment/contact_pairs.py): the touching pairs at a
frame's X(n) and X(n-1), taken from the device's neighbour lists when they hold them for sure
and found by a search otherwise, are those of a scan of every pair; the lists are refused for
positions too far from where they were built."""

import numpy as np

from tcement import links as L
from test_contacts import random_contact_scene


def scan(sim, x) -> np.ndarray:
    """Every touching pair (i < j, sorted) by a scan of all pairs: both collide, different atoms,
    closer than r_i + r_j, not joined by an intact cement link."""
    c = sim.solver.env.contacts
    r, atom, collide = c.radius_np, sim.model.np["atom"], c.collide_np
    i, j = np.triu_indices(sim.model.n, 1)
    d = np.linalg.norm(x[i] - x[j], axis=1)
    ok = collide[i] & collide[j] & (atom[i] != atom[j]) & (d < r[i] + r[j])
    t = sim.model.links
    intact = (t.type == L.CEMENT) & (sim.link_states() == 0)
    cemented = {tuple(sorted(p)) for p in t.pairs[intact].tolist()}
    keep = [k for k in np.nonzero(ok)[0] if (int(i[k]), int(j[k])) not in cemented]
    return np.column_stack([i[keep], j[keep]]).astype(np.int64) if keep else np.zeros((0, 2), np.int64)


def _scene(seed):
    b = random_contact_scene(seed, "grid")
    b.set_radius([40], 0.03)  # a big mass (a bob): outside the lists, checked against every mass
    return b.finalize(dt=1e-4, precision="f64", check_stability=False)


def test_a_frames_contacts_from_the_lists_or_a_search_are_those_of_a_scan():
    for seed in (5, 6):
        sim = _scene(seed)
        sources = []
        for _ in range(12):
            sim.step(40)
            c = sim.solver.env.contacts  # (a new grid after a growth)
            x, xp = sim.positions(), sim.previous_positions()
            p, pp = c.pairs_numpy_both(x, xp)
            sources.append(c.host.source)
            assert np.array_equal(p, scan(sim, x)) and np.array_equal(pp, scan(sim, xp))
            assert c.energy_both(x, xp) == (c.energy(x), c.energy(xp))  # one set of candidates or two
        assert "lists" in sources  # the device's lists served most frames
        sim.close()


def test_the_lists_are_refused_where_they_may_miss_a_pair():
    """Positions moved 0.9 skin (in random directions) from the state's, a pending rebuild, and
    a grid without lists: each time the pairs come from a search, and equal the scan's."""
    sim = _scene(7)
    sim.step(40)
    c = sim.solver.env.contacts
    x = sim.positions()
    c.pairs_numpy(x)
    assert c.host.source == "lists"
    rng = np.random.default_rng(3)
    d = rng.normal(size=x.shape)
    moved = x + 0.9 * c.params_law.skin * d / np.linalg.norm(d, axis=1, keepdims=True)
    p = c.pairs_numpy(moved)
    assert np.array_equal(p, scan(sim, moved))
    assert c.host.source == "search"
    p, pp = c.pairs_numpy_both(x, moved)  # X(n) within the lists' reach, X(n-1) not: both searched
    assert np.array_equal(p, scan(sim, x)) and np.array_equal(pp, scan(sim, moved))
    assert c.host.source == "search"
    c.request_rebuild()  # what a host write of positions does: the lists are stale until the next step
    assert np.array_equal(c.pairs_numpy(x), scan(sim, x)) and c.host.source == "search"
    sim.close()
    brute = random_contact_scene(7, "brute").finalize(dt=1e-4, precision="f64", check_stability=False)
    brute.step(40)
    y = brute.positions()
    assert np.array_equal(brute.solver.env.contacts.pairs_numpy(y), scan(brute, y))
    assert brute.solver.env.contacts.host.source == "search"
    brute.close()


def test_far_from_the_origin_in_f32_the_lists_are_trusted_only_as_far_as_their_rounding_allows():
    """Two masses of other atoms 1 km out, just beyond the lists' reach (r_i + r_j + skin) when
    the lists were built, each then moved almost half the skin towards the other: they touch.
    The lists' build positions are rounded to f32 (6e-5 m there, more than the half skin's
    margin), so the lists cannot be trusted that far and the search finds the pair (without the
    rounding allowance the lists answered no pair: found by the session's review). Near the
    origin the same moves are within the lists' reach."""
    import tcement as tc

    r = s = 0.005
    d = 2 * r + s + 2e-6
    for x0, trusted in ((1000.00003, False), (0.5, True)):  # (there the f32 rounding brings the pair in reach)
        b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
        b.add_masses(np.array([[x0 - d / 2, 0.3, 0.3], [x0 + d / 2, 0.3, 0.3]]), 0.01, atom=[0, 1])
        b.enable_collisions(tc.ViscoElasticBuffer(stiffness=100.0, threshold=2 * r, damping=0.0))
        sim = b.finalize(dt=1e-4, precision="f32", execution="serial", check_stability=False)
        sim.step(1)
        c = sim.solver.env.contacts
        build, _, count = c.lists()
        y = build.copy()
        y[0, 0] += 0.4994 * s
        y[1, 0] -= 0.4994 * s
        p = c.pairs_numpy(y)
        assert np.array_equal(p, scan(sim, y))
        assert (c.host.source == "lists") == trusted
        if trusted:  # near the origin the pair was not in the lists, nor touching: the test is fair
            assert count.tolist() == [0, 0] and len(p) == 0
        else:
            assert p.tolist() == [[0, 1]]
        sim.close()
