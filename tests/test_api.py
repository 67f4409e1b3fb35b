"""Public API items of the README that no other test runs: pendulum planes, plain-buffer
collisions, attached_to_supports, set_positions(keep_velocities=False)."""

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


def test_attached_to_supports_follows_the_intact_cement_from_the_ceiling():
    """A fixed ceiling cube, two cubes cemented below it in a chain, a third one uncemented:
    the chain hangs from the ceiling; pulling the lower chain cube past d_free detaches it."""
    cube = tc.atoms.cube()
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    ceiling = b.add_atom(cube, position=(0, 0, 0.06), fixed=True)
    c0 = b.add_atom(cube, position=(0, 0, 0.04))
    c1 = b.add_atom(cube, position=(0, 0, 0.02))
    c2 = b.add_atom(cube, position=(0, 0, 0.0))
    b.cement(tc.Cement(stiffness=500.0), contact_distance=0.0105, atom_pairs=[(ceiling, c0), (c0, c1)])
    sim = b.finalize(dt=1e-4, precision="f64", steps_per_launch=1)
    assert sim.attached_to_supports() == [c0, c1]
    assert sim.fragments() == [[c0, c1], [c2]]
    x = sim.positions()
    x[b.atom_masses(c1), 2] -= 0.002  # 20 % stretch: beyond d_free
    sim.set_positions(x, keep_velocities=False)
    sim.step(1)
    assert sim.attached_to_supports() == [c0]
    assert sim.fragments() == [[c0], [c1], [c2]]
    sim.close()


def test_set_positions_keeps_or_zeroes_the_velocities():
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    b.add_mass((0.0, 0.0, 0.0), mass=1.0, velocity=(1.0, 2.0, 3.0))
    b.add_mass((1.0, 0.0, 0.0), mass=1.0, fixed=True)
    sim = b.finalize(dt=1e-3, precision="f64", steps_per_launch=1)
    sim.step(10)
    v = sim.velocities()
    np.testing.assert_allclose(v[0], (1.0, 2.0, 3.0), rtol=1e-12)
    x = sim.positions() + [[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]
    sim.set_positions(x)  # default: velocities kept
    np.testing.assert_allclose(sim.velocities(), v, rtol=1e-9)
    sim.set_positions(x, keep_velocities=False)
    assert np.array_equal(sim.positions(), x) and np.array_equal(sim.velocities(), np.zeros((2, 3)))
    sim.step(100)
    assert np.array_equal(sim.positions(), x)  # at rest it stays where it was put
    sim.close()
