"""The pendulum (the paper's destroyer): ``add_pendulum`` puts the bob in the vertical plane it
is given and it swings in that plane, its small-angle period, and a heavy bob hitting a column
with no NaN and no energy gained."""

import numpy as np
import pytest

import tcement as tc

G = 9.81


@pytest.mark.parametrize("plane,direction", [
    ("xz", (1.0, 0.0)),
    ("yz", (0.0, 1.0)),
    ((3.0, 4.0, 0.7), (0.6, 0.8)),  # a horizontal swing direction; its z is ignored
])
def test_pendulum_plane_places_the_bob_in_that_vertical_plane(plane, direction):
    b = tc.SceneBuilder(gravity=(0, 0, -G))
    pivot, L, a = np.array([0.1, -0.2, 1.0]), 0.5, 0.4
    bob = b.add_pendulum(pivot=pivot, bob_mass=2.0, length=L, angle=a, plane=plane)
    e = np.array([direction[0], direction[1], 0.0])
    # lifted towards -direction, so that it swings towards +direction
    expect = pivot + L * (-np.sin(a) * e - np.cos(a) * np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(b.positions()[bob], expect, rtol=0, atol=1e-15)
    assert b.pendulum == (bob - 1, bob)


def test_yz_pendulum_swings_in_its_plane():
    b = tc.SceneBuilder(gravity=(0, 0, -G))
    bob = b.add_pendulum(pivot=(0.0, 0.0, 1.0), bob_mass=2.0, length=0.5, angle=0.3, plane="yz")
    sim = b.finalize(dt=0.5 * b.max_stable_dt(), precision="f64", steps_per_launch=1)
    ys = []
    for _ in range(40):
        sim.step(50)
        ys.append(sim.positions()[bob, 1])
    assert np.all(sim.positions()[:, 0] == 0.0)  # nothing ever moves along x
    assert min(ys) < -0.1 and max(ys) > 0.1  # it swings through the bottom, along y
    sim.close()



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
