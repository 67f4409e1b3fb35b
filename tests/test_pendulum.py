"""The pendulum (the paper's destroyer): its small-angle period, and a heavy bob hitting a column
with no NaN and no energy gained."""

import numpy as np

import tcement as tc

G = 9.81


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
