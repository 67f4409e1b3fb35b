"""Contacts, ground bumper and dry friction, foundations, pendulum (issue 5)."""

import numpy as np
import pytest

import tcement as tc
from tcement.environment import contact_pairs_numpy

G = 9.81


RADIUS = 0.006  # contact radius of random_contact_scene (half the buffer threshold)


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


def block_on_ground(mu_s, mu_k, v0=(0.0, 0.0, 0.0), gravity=(0.0, 0.0, -G), dt=1e-4, atom=None):
    b = tc.SceneBuilder(gravity=gravity, medium_damping=0.0)
    atom = atom or tc.atoms.cube()
    # resting on its bumpers: bottom masses sit at the ground radius minus the static sag
    k_ground = 2e4
    b.add_atom(atom, position=(0, 0, 0.005 - atom.total_mass * G / (4 * k_ground)), velocity=v0)
    fr = tc.DryFriction(static=mu_s, kinetic=mu_k) if mu_s > 0 else None
    b.add_ground(height=0.0, stiffness=k_ground, damping=2.0, friction=fr, radius=0.005)
    return b.finalize(dt=dt, precision="f64")


def com(sim, ids=slice(0, 8)):
    return sim.positions()[ids].mean(0)


def test_sliding_block_decelerates_at_mu_k_g():
    mu_k = 0.4
    sim = block_on_ground(0.5, mu_k, v0=(1.5, 0.0, 0.0))
    sim.step(500)  # let the bumper transient settle
    ts, xs = [], []
    for _ in range(100):
        sim.step(20)
        ts.append(sim.time)
        xs.append(com(sim)[0])
    ts, xs = np.array(ts), np.array(xs)
    vx = np.gradient(xs, ts)
    assert np.all(vx > 0.05)  # still sliding over the window
    a = -np.polyfit(ts, vx, 1)[0]
    assert abs(a - mu_k * G) / (mu_k * G) < 0.02, a


@pytest.mark.parametrize("theta_deg,sticks", [(15.0, True), (35.0, False)])
def test_block_on_slope(theta_deg, sticks):
    """A slope is the ground under tilted gravity. tan 15 deg = 0.27 < mu_s = 0.5: no creep;
    tan 35 deg = 0.70 > 0.5: slides with a = g (sin - mu_k cos)."""
    th = np.radians(theta_deg)
    mu_s, mu_k = 0.5, 0.4
    g = (G * np.sin(th), 0.0, -G * np.cos(th))
    sim = block_on_ground(mu_s, mu_k, gravity=g, dt=2e-4)
    sim.step(2500)  # 0.5 s to settle on the bumpers
    x0 = com(sim)[0]
    t0 = sim.time
    if sticks:
        sim.step(25_000)  # 5 s
        assert abs(com(sim)[0] - x0) < 1e-6
    else:
        ts, xs = [], []
        for _ in range(50):
            sim.step(25)
            ts.append(sim.time - t0)
            xs.append(com(sim)[0] - x0)
        a = 2 * np.polyfit(ts, xs, 2)[0]
        expect = G * (np.sin(th) - mu_k * np.cos(th))
        assert abs(a - expect) / expect < 0.02, (a, expect)


def test_drop_from_2m_does_not_tunnel():
    """Dropped from 2 m, v = sqrt(2 g h) at impact. The worst case puts the whole atom's kinetic
    energy in one bumper: penetration p <= v sqrt(M / k). No mass may go deeper."""
    h, k = 2.0, 2e4
    b = tc.SceneBuilder(gravity=(0, 0, -G))
    atom = tc.atoms.cube()
    b.add_atom(atom, position=(0, 0, h))
    b.add_ground(height=0.0, stiffness=k, damping=1.0, radius=0.005)
    probe = b.max_stable_dt()
    sim = b.finalize(dt=probe, precision="f64")
    v = np.sqrt(2 * G * h)
    p_max = v * np.sqrt(atom.total_mass / k)
    lowest = np.inf
    for _ in range(int(0.8 / sim.dt / 2)):
        sim.step(2)
        lowest = min(lowest, sim.positions()[:8, 2].min() - 0.005)
    assert lowest < 0  # it did hit
    assert -lowest < p_max, (lowest, p_max)
    assert np.all(np.isfinite(sim.positions()))


def test_stack_of_five_rests_without_jitter():
    """A pile of 5 lego atoms (3 on the ground, 2 on top in running bond, studs in hollows) on
    the ground with friction and contacts comes to rest: kinetic energy below 1e-9 J.
    (A single tower of 5 bricks on point contacts this soft is an inverted pendulum and topples;
    that is physics, not jitter.)"""
    from tcement.atoms.stacking import running_bond_offsets

    atom = tc.atoms.lego()
    b = tc.SceneBuilder(gravity=(0, 0, -G), medium_damping=0.02)
    offs = running_bond_offsets(atom, 3, 2)[:5]
    for o in offs:
        b.add_atom(atom, position=np.array([0, 0, 0.005]) + o)
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0, friction=tc.DryFriction(0.6, 0.5))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=1e4, threshold=0.01, damping=2.0))
    dt = 0.5 * b.max_stable_dt()
    sim = b.finalize(dt=dt, precision="f64")
    x0 = sim.positions()
    ke = []
    for _ in range(12):
        sim.step(int(0.2 / dt))
        ke.append(sim.energy()["kinetic"])
    assert ke[-1] < 1e-9, ke
    assert ke[-1] < ke[-4]  # still decaying, no sustained jitter
    x = sim.positions()[: 5 * atom.n_masses]
    drift = np.abs(x[:, :2] - x0[: 5 * atom.n_masses, :2]).max()
    assert drift < 0.1 * atom.mesh  # still stacked in place


def test_foundations_hold():
    b = tc.SceneBuilder(gravity=(0, 0, -G))
    a = b.add_atom(tc.atoms.cube(), position=(0, 0, 0.005), velocity=(0.5, 0, 0))
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0)
    low = b.atom_masses(a)[b.positions()[b.atom_masses(a), 2] < 0.006]
    b.fasten(low, stiffness=5e3, damping=1.0)
    sim = b.finalize(dt=1e-4, precision="f64")
    x0 = sim.positions()[low]
    sim.step(5000)
    assert np.max(np.linalg.norm(sim.positions()[low] - x0, axis=1)) < 2e-3
    assert np.max(np.abs(sim.velocities()[b.atom_masses(a)])) < 0.05


def test_pendulum_small_angle_period():
    Lp = 0.5
    b = tc.SceneBuilder(gravity=(0, 0, -G))
    bob = b.add_pendulum(pivot=(0, 0, 1.0), bob_mass=2.0, length=Lp, angle=0.05, plane="xz")
    dt = 0.5 * b.max_stable_dt()
    sim = b.finalize(dt=dt, precision="f64")
    xs = []
    nstep = max(1, int(1e-3 / dt))
    for _ in range(int(3.0 / (nstep * dt))):
        sim.step(nstep)
        xs.append(sim.positions()[bob, 0])
    xs = np.array(xs)
    s = np.nonzero((xs[:-1] < 0) & (xs[1:] >= 0))[0]
    tcross = (s + (-xs[s]) / (xs[s + 1] - xs[s])) * nstep * dt
    period = np.mean(np.diff(tcross))
    # finite amplitude correction (1 + a^2/16) is 1.6e-4: well inside 1 %
    assert abs(period - 2 * np.pi * np.sqrt(Lp / G)) / (2 * np.pi * np.sqrt(Lp / G)) < 0.01


def test_heavy_pendulum_hits_column_no_nan_no_energy_gain(bob_energy):
    """The bob (80 kg) holds nearly all the energy; the column gets about 0.25 J from the hit.
    The total may rise by no more than 0.5 mJ (the bob's own integration noise is 0.2 mJ) plus 1 %
    of what the bob has lost: the column never holds more energy than it was given."""
    atom = tc.atoms.cube()
    b = tc.SceneBuilder(gravity=(0, 0, -G), medium_damping=0.001)
    ids = [b.add_atom(atom, position=(0, 0, 0.005 + 0.02 * k)) for k in range(4)]
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0, friction=tc.DryFriction(0.6, 0.5))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=3000.0, threshold=0.01, damping=0.2))
    b.cement(tc.Cement(stiffness=2000.0, damping=0.2), contact_distance=0.0105)
    # 1000:1 against one atom (0.08 kg); swings through the column at ~1.3 m/s
    bob = b.add_pendulum(pivot=(0.005, 0.005, 0.5), bob_mass=1000 * atom.total_mass, length=0.46,
                         angle=0.6, plane="xz", bob_radius=0.01)
    dt = 0.9 * b.max_stable_dt()
    sim = b.finalize(dt=dt, precision="f64")
    e_bob = bob_energy(b, sim)
    e0, eb0 = sim.energy()["total"], e_bob()
    lost = 0.0
    for _ in range(100):
        sim.step(int(0.005 / dt))
        x = sim.positions()
        assert np.all(np.isfinite(x))
        lost = max(lost, eb0 - e_bob())
        gain = sim.energy()["total"] - e0
        assert gain <= 5e-4 + 0.01 * lost, (gain, lost)
    assert lost > 0.1  # it did hit the column, and gave it energy
    assert sim.broken_links() > 0  # and broke it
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


def test_a_blow_up_stops_every_execution_after_the_same_step():
    """Serial launches break out of their step loop at a blow-up; parallel launches must skip
    the steps after it too, so the step count and the state reported agree."""
    ends = []
    for execution, substeps in (("serial", 9), ("parallel", 9), ("parallel", 1)):
        b = tc.SceneBuilder(gravity=(0, 0, 0))
        a = b.add_mass((0, 0, 0), mass=0.001)
        c = b.add_mass((0.1, 0, 0), mass=0.001)
        b.add_link(a, c, tc.ViscoElastic(stiffness=1e9), rest_length=0.05)  # far over the bound
        sim = b.finalize(dt=1e-3, check_stability=False, steps_per_launch=substeps, execution=execution)
        with pytest.raises(tc.SimulationBlowUp, match="at step 1 "):
            sim.step(100)
        ends.append((sim.steps, sim.positions()))
        sim.close()
    assert [e[0] for e in ends] == [2, 2, 2]
    assert all(np.array_equal(e[1], ends[0][1], equal_nan=True) for e in ends)
