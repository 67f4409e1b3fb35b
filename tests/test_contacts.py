"""Contacts between atoms (environment/contacts.py, contact_funcs.py): a plain buffer's force is
k times the overlap, measured from the kernel's steps; the grid's pairs equal a brute-force scan
bit for bit and a numpy oracle of the buffer force, intact cement keeps its masses out of the
contacts until it breaks, stale lists are rebuilt inside a launch the same way in every
execution, and a cell overflow grows the grid once, keeping every contact."""

import numpy as np
import pytest

import tcement as tc

G = 9.81


RADIUS = 0.006  # contact radius of random_contact_scene (half the buffer threshold)


def test_plain_buffer_collisions_repel_with_k_times_overlap():
    """enable_collisions(tc.Buffer(k, threshold)): radius threshold / 2 per mass, force
    k (r_i + r_j - d), no damping; measured from the kernel's steps."""
    k, m, thr = 400.0, 0.01, 0.01
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    b.add_mass((0.0, 0, 0), mass=m, velocity=(0.2, 0, 0))
    b.add_mass((0.012, 0, 0), mass=m, velocity=(-0.2, 0, 0))
    b.enable_collisions(tc.Buffer(stiffness=k, threshold=thr))
    sim = b.finalize(dt=1e-4, precision="f64", steps_per_launch=1)
    touched = 0
    for _ in range(250):  # 5 ms to close the gap, 11 ms of contact
        xp, xc = sim.previous_positions(), sim.positions()
        sim.step(1)
        d = xc[1, 0] - xc[0, 0]
        f = m * (sim.positions()[1, 0] - 2 * xc[1, 0] + xp[1, 0]) / sim.dt ** 2
        expect = k * (thr - d) if d < thr else 0.0
        assert abs(f - expect) <= 1e-9 * k * thr, (d, f, expect)
        touched += d < thr
    assert touched > 50
    x = sim.positions()
    assert x[1, 0] - x[0, 0] > thr  # apart again
    v = sim.velocities()
    assert v[1, 0] - v[0, 0] == pytest.approx(0.4, rel=1e-3)  # an undamped buffer: elastic bounce
    sim.close()



def random_contact_scene(seed, broad_phase, n=160, far=16, clump=20):
    """Random masses in small atoms (pairs of linked masses) in a 10 cm box, a few up to 30 cm
    away (a grid of a few hundred thousand 18 mm cells), ``clump`` of them packed into one cell
    (it overflows the capacity of 8: the grid must grow), and cement links between masses of
    different atoms within contact range (intact cement must keep them out of the contacts)."""
    rng = np.random.default_rng(seed)
    b = tc.SceneBuilder(gravity=(0, 0, -G))
    x = rng.uniform(0, 0.1, (n, 3))
    x[:far] += rng.uniform(-0.3, 0.3, (far, 3))
    x[far:far + clump] = 0.05 + rng.uniform(0, 0.008, (clump, 3))
    v = rng.normal(0, 0.5, (n, 3))
    atom = np.arange(n) // 2
    b.add_masses(x, rng.uniform(0.005, 0.02, n), velocities=v, atom=atom)
    pairs = np.stack([np.arange(0, n, 2), np.arange(1, n, 2)], 1)
    b.add_links(pairs, tc.ViscoElastic(stiffness=100.0, damping=0.01))
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    close = np.argwhere((d < 2 * RADIUS) & (atom[:, None] < atom[None, :]))
    b.add_links(close[::4][:10], tc.Cement(stiffness=100.0))  # rest length: their distance now
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=500.0, threshold=2 * RADIUS, damping=0.05),
                        broad_phase=broad_phase, cell_capacity=8)
    return b


def oracle_step(sim, k=500.0, z=0.05):
    """X(n+1) from numpy: links (tcement.reference), gravity and the contact buffer between
    masses of different atoms closer than 2 RADIUS and not joined by an intact cement link."""
    from tcement import links as L
    from tcement import reference

    b = sim.builder
    x, xp, m = sim.positions(), sim.previous_positions(), b.masses()
    t = b.link_table()
    state = sim.link_states()
    xn, _ = reference.step(x, xp, m, b.fixed(), t, sim.dt, gravity=b.gravity, state=state)
    atom = b.atom_ids()
    dx = x[:, None] - x[None]
    d = np.linalg.norm(dx, axis=2)
    dp = np.linalg.norm(xp[:, None] - xp[None], axis=2)
    touch = (d < 2 * RADIUS) & (atom[:, None] != atom[None, :])
    cem = (t.type == L.CEMENT) & (state == 0)
    skipped = 0
    for i, j in t.pairs[cem]:
        skipped += int(touch[i, j])
        touch[i, j] = touch[j, i] = False
    fs = np.where(touch, k * (2 * RADIUS - d) - z * (d - dp) / sim.dt, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.nansum(np.where(touch[..., None], fs[..., None] * dx / d[..., None], 0.0), axis=1)
    return xn + sim.dt ** 2 * f / m[:, None], skipped, int(touch.sum()) // 2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grid_contacts_equal_brute_force_bitwise(seed):
    sims = []
    for bp in ("grid", "brute"):
        b = random_contact_scene(seed, bp)
        sims.append(b.finalize(dt=1e-4, precision="f64", check_stability=False, steps_per_launch=3))
    grid, brute = sims
    # the first step against the numpy oracle: contacts exist, and intact cement pairs in contact
    # range were left out of them
    expect, skipped, touching = oracle_step(grid)
    assert touching > 20 and skipped >= 5, (touching, skipped)
    grid.step(1)
    brute.step(1)
    assert np.allclose(grid.positions(), expect, rtol=0, atol=1e-12)
    assert np.array_equal(grid.positions(), brute.positions())
    for _ in range(15):
        grid.step(3)
        brute.step(3)
        assert np.array_equal(grid.positions(), brute.positions())
    assert np.array_equal(grid.link_states(), brute.link_states())
    # the clump overflowed a cell: the grid grew, and lost nothing doing so
    assert grid.stats()["grid_growths"] > 0
    for s in sims:
        s.close()


def test_contacts_skip_intact_cement_and_resume_after_break():
    """Two masses of different atoms 9 mm apart (contact range 10 mm) joined by cement at rest
    length: no contact force while the cement is intact. Pulled apart past d_free the cement
    breaks; pushed back together, the contact buffer (and nothing else) repels them:
    f = k (r_i + r_j - d), measured from the kernel's steps, and they fly apart again."""
    k, m = 500.0, 0.01
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    b.add_mass((0.0, 0, 0), mass=m)
    b.add_mass((0.009, 0, 0), mass=m)
    link = b.add_link(0, 1, tc.Cement(stiffness=100.0), rest_length=0.009)
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=k, threshold=0.01))
    sim = b.finalize(dt=1e-4, precision="f64", steps_per_launch=1)  # one kernel to compile
    x0 = sim.positions()
    sim.step(10)
    assert np.array_equal(sim.positions(), x0)  # intact cement at rest: no contact force
    sim.set_velocities(np.array([[-0.1, 0, 0], [0.1, 0, 0]]))
    sim.step(100)
    assert sim.link_states()[link] == 1 and sim.positions()[1, 0] - sim.positions()[0, 0] > 0.0096
    sim.set_velocities(np.array([[0.1, 0, 0], [-0.1, 0, 0]]))
    checked, closest = 0, np.inf
    for _ in range(200):
        xp, xc = sim.previous_positions(), sim.positions()
        sim.step(1)
        d = xc[1, 0] - xc[0, 0]
        closest = min(closest, d)
        f = m * (sim.positions()[1, 0] - 2 * xc[1, 0] + xp[1, 0]) / sim.dt ** 2
        expect = k * (0.01 - d) if d < 0.01 else 0.0
        assert abs(f - expect) <= 1e-9 * k * 0.01, (d, f, expect)
        checked += d < 0.01
    assert checked > 20 and closest < 0.0095  # they did come back within contact range
    v = sim.velocities()
    assert v[1, 0] - v[0, 0] > 0.15  # repelled: flying apart again at about their speed
    assert sim.link_states()[link] == 1  # latched for ever
    sim.close()


def test_serial_fused_and_single_launches_give_the_same_bits_through_device_rebuilds():
    """Fast masses make the contact lists go stale within a launch: the device-side check must
    rebuild them between two steps of the same launch. Serial execution (one launch for all the
    steps), parallel fused launches of 9 and parallel single steps must give the same bits."""
    sims = []
    for execution, substeps in (("serial", 9), ("parallel", 9), ("parallel", 1)):
        b = random_contact_scene(3, "grid")
        sims.append(b.finalize(dt=1e-4, precision="f64", check_stability=False, steps_per_launch=substeps,
                               execution=execution))
    # and the O(N^2) scan, which needs no lists at all
    sims.append(random_contact_scene(3, "brute").finalize(dt=1e-4, precision="f64", check_stability=False,
                                                           steps_per_launch=9, execution="serial"))
    skin = sims[0].builder.collisions.skin
    v = sims[0].velocities()
    # half a skin in about 5 steps: several rebuilds inside every launch of 9 or more steps
    v *= (skin / 2 / 5 / 1e-4) / np.linalg.norm(v, axis=1, keepdims=True)
    for s in sims:
        s.set_velocities(v)
    ref = sims[0]
    for _ in range(6):
        for s in sims:
            s.step(27)
        for s in sims[1:]:
            assert np.array_equal(ref.positions(), s.positions())
            assert np.array_equal(ref.previous_positions(), s.previous_positions())
    assert [s.execution["mode"] for s in sims] == ["serial", "parallel", "parallel", "serial"]
    # one launch per step() call (no host round trip for the grid check), plus one more after
    # each grid growth (a cell overflow stops the launch before any force uses the lists)
    assert ref.solver.launches["serial"] == 6 + ref.stats()["grid_growths"]
    # more rebuilds than launches: lists were rebuilt between two steps of one launch
    assert ref.stats()["grid_rebuilds"] > ref.solver.launches["serial"]
    rebuilds = [s.stats()["grid_rebuilds"] for s in sims[:3]]
    assert rebuilds == [rebuilds[0]] * 3  # the same exact criterion, whatever the launches
    for s in sims:
        s.close()


def test_one_search_finds_the_contacts_and_energies_of_both_positions():
    """A frame's energy needs the contacts at X(n) and at X(n-1): one search at X(n), widened by
    the largest move, gives the pairs (same order) and energies (same bits) of two searches, for
    small and big masses, while the two sets differ."""
    b = random_contact_scene(5, "grid")
    b.set_radius([40], 0.03)  # a big mass (a bob) among the small ones
    sim = b.finalize(dt=1e-4, precision="f64", check_stability=False)
    c = sim.solver.env.contacts
    assert len(c.big_np) == 1
    x = sim.positions()
    rng = np.random.default_rng(1)
    for scale in (0.2, 0.45):  # moves up to this many small contact radii
        xp = x + rng.uniform(-1, 1, x.shape) * scale * RADIUS / np.sqrt(3)
        p, pp = c.pairs_numpy_both(x, xp)
        want, want_p = c.pairs_numpy(x), c.pairs_numpy(xp)
        assert np.array_equal(p, want) and np.array_equal(pp, want_p)
        assert len({tuple(q) for q in want} ^ {tuple(q) for q in want_p}) >= 2
        assert np.any(want == 40) and np.any(want_p == 40)
        assert c.energy_both(x, xp) == (c.energy(x), c.energy(xp))
    sim.close()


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
