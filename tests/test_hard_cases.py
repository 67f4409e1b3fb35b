"""Whole scenes on hard cases, end to end: cement far stiffer than the atoms at the bound step, a
heavy pendulum at 10 m/s, a tall column falling flat, ten seconds of resting contact, a million
undamped steps: no NaN, no tunnelling, no energy gain, no creep."""

import numpy as np

import tcement as tc

G = 9.81


def assert_finite(sim):
    x = sim.positions()
    assert np.all(np.isfinite(x))
    return x


def test_cement_1e4_stiffer_than_atoms_at_bound_step():
    atom = tc.atoms.cube()  # k = 2000 N/m links
    b = tc.SceneBuilder(gravity=(0, 0, -G), medium_damping=0.001)
    for k in range(3):
        b.add_atom(atom, position=(0, 0, 0.005 + 0.02 * k))
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0)
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=3000.0, threshold=0.01, damping=0.2))
    b.cement(tc.Cement(stiffness=2e7, damping=0.5), contact_distance=0.0105)
    dt = 0.95 * b.max_stable_dt()
    sim = b.finalize(dt=dt, precision="f64")
    e0 = sim.energy()["total"]
    sim.step(20_000)
    assert_finite(sim)
    assert sim.energy()["total"] <= e0 + 1e-9
    assert sim.broken_links() == 0


def test_heavy_pendulum_at_10_m_per_s(bob_energy):
    """A bob 1000x heavier than a block hits a cemented column at 10 m/s. The bob holds 4 kJ and
    gives the column about 1 J: the total may rise by no more than 5 mJ (the bob's integration
    noise is ~3 mJ) plus 1 % of what the bob has lost."""
    atom = tc.atoms.cube()
    b = tc.SceneBuilder(gravity=(0, 0, -G), medium_damping=0.001)
    for k in range(5):
        b.add_atom(atom, position=(0, 0, 0.005 + 0.02 * k))
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0, friction=tc.DryFriction(0.6, 0.5))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=5000.0, threshold=0.01, damping=0.2))
    b.cement(tc.Cement(stiffness=2000.0, damping=0.2), contact_distance=0.0105)
    L_rod = 0.5
    v = 10.0
    # 10 m/s is more than a release from any angle gives (v^2 > 4 g L): launch the bob instead
    # hanging at rest length 10 cm before the column, at mid-height, then launched along +x
    bob = b.add_pendulum(pivot=(-0.1, 0.005, 0.05 + L_rod), bob_mass=1000 * atom.total_mass,
                         length=L_rod, angle=0.0, plane="xz", bob_radius=0.01)
    dt = 0.9 * b.max_stable_dt()
    sim = b.finalize(dt=dt, precision="f64")
    e_bob = bob_energy(b, sim)
    # launched with the rod already at its running tension m (g + v^2 / L): no rod vibration
    x = sim.positions()
    x[bob, 2] -= e_bob.m * (G + v * v / L_rod) / e_bob.k
    xp = x.copy()
    xp[bob, 0] -= v * dt
    sim.set_positions(x, previous=xp)
    e0, eb0 = sim.energy()["total"], e_bob()
    lost = 0.0
    for _ in range(40):
        sim.step(int(0.002 / dt))
        assert_finite(sim)
        lost = max(lost, eb0 - e_bob())
        gain = sim.energy()["total"] - e0
        assert gain <= 5e-3 + 0.01 * lost, (gain, lost)
    assert lost > 0.5
    x = sim.positions()[: 5 * atom.n_masses]
    assert np.all(x[:, 2] > -0.01)  # nothing tunnelled through the ground
    assert sim.broken_links() > 0
    sim.close()


def test_twenty_block_column_falls_flat():
    atom = tc.atoms.cube()
    b = tc.SceneBuilder(gravity=(0, 0, -G), medium_damping=0.002)
    for k in range(20):
        b.add_atom(atom, position=(0.0015 * k, 0, 0.005 + 0.02 * k))  # leaning: it will fall
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0, friction=tc.DryFriction(0.6, 0.5))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=5000.0, threshold=0.01, damping=0.5))
    b.cement(tc.Cement(stiffness=3000.0, damping=0.2), contact_distance=0.0105)
    dt = 0.9 * b.max_stable_dt()
    sim = b.finalize(dt=dt, precision="f32")
    e0 = sim.energy()["total"]
    for _ in range(15):
        sim.step(int(0.1 / dt))
        x = assert_finite(sim)[: 20 * atom.n_masses]
        assert x[:, 2].min() > -0.01  # no tunnelling through the ground
        assert sim.energy()["total"] <= e0 * (1 + 1e-3)
    x = sim.positions()[: 20 * atom.n_masses]
    assert x[:, 2].max() < 0.2  # it is down (standing it was 0.4 m tall)


def test_resting_contact_ten_seconds_no_creep():
    atom = tc.atoms.lego()
    b = tc.SceneBuilder(gravity=(0, 0, -G), medium_damping=0.02)
    b.add_atom(atom, position=(0, 0, 0.005))
    b.add_ground(height=0.0, stiffness=2e4, damping=2.0, friction=tc.DryFriction(0.6, 0.5))
    dt = 0.9 * b.max_stable_dt()
    sim = b.finalize(dt=dt, precision="f64")
    sim.step(int(1.0 / dt))
    x1 = sim.positions()
    sim.step(int(10.0 / dt))
    x2 = sim.positions()
    n = atom.n_masses
    touching = x1[:n, 2] < 0.006
    assert touching.sum() >= 4
    assert np.array_equal(x2[:n][touching, :2], x1[:n][touching, :2])  # stuck: not a bit of creep
    assert np.max(np.abs(x2[:n] - x1[:n])) < 1e-7  # the rest only relaxes, 1e-5 mesh lengths
    assert sim.energy()["kinetic"] < 1e-12


def test_million_steps_undamped_atom_energy_band():
    atom = tc.atoms.cube(damping=0.0)
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    rng = np.random.default_rng(4)
    ids = b.atom_masses(b.add_atom(atom))
    b.set_positions(ids, b.positions()[ids] + rng.normal(0, 1e-4, (len(ids), 3)))
    dt = 0.25 * b.max_stable_dt()
    sim = b.finalize(dt=dt, precision="f64")
    e = []
    for _ in range(100):
        sim.step(10_000)
        e.append(sim.energy()["total"])
    e = np.array(e)
    assert sim.steps == 1_000_000
    assert np.all(np.isfinite(e))
    assert np.max(np.abs(e - e[0])) < 0.1 * e[0]  # an O((w T)^2) band, w T ~ 0.5 here
    assert abs(e[-10:].mean() - e[:10].mean()) < 0.01 * e[0]  # no drift
