"""Static dry friction on the ground, inside the band mu_k < tan(theta) < mu_s where only the
static coefficient can hold a body, and the break-away force mu_s N under a slowly growing pull.

A slope is the ground under tilted gravity. Bodies start at their static sag on the bumper
(N = m g cos(theta) from the first step, no bouncing), so a correct ground holds them from step 0
without a bit of creep; a ground that used mu_k as the sticking threshold lets them slide."""

import numpy as np
import pytest

import tcement as tc

G = 9.81
MU_S, MU_K = 0.6, 0.5
K_GROUND = 2e4


def tilted(theta):
    return (G * np.sin(theta), 0.0, -G * np.cos(theta))


def single_mass(theta, m=0.01, dt=2e-4):
    b = tc.SceneBuilder(gravity=tilted(theta))
    b.add_mass((0.0, 0.0, -m * G * np.cos(theta) / K_GROUND), mass=m)
    b.add_ground(height=0.0, stiffness=K_GROUND, damping=2.0, friction=tc.DryFriction(MU_S, MU_K), radius=0.0)
    return b.finalize(dt=dt, precision="f64"), np.arange(1)


def flat_atom(theta, dt=2e-4):
    """The lath (12 masses, all in one plane) lying flat: every mass carries its own weight."""
    atom = tc.atoms.lath()
    m = atom.masses[0]
    assert np.ptp(atom.positions[:, 2]) == 0.0 and np.all(atom.masses == m)
    b = tc.SceneBuilder(gravity=tilted(theta), medium_damping=0.0)
    a = b.add_atom(atom, position=(0.0, 0.0, -m * G * np.cos(theta) / K_GROUND - atom.positions[0, 2]))
    b.add_ground(height=0.0, stiffness=K_GROUND, damping=2.0, friction=tc.DryFriction(MU_S, MU_K), radius=0.0)
    return b.finalize(dt=dt, precision="f64"), b.atom_masses(a)


BODIES = {"mass": single_mass, "flat_atom": flat_atom}


@pytest.mark.parametrize("body", BODIES)
def test_sticks_inside_the_static_band_with_zero_creep(body):
    th = np.arctan(0.55)  # mu_k = 0.5 < tan = 0.55 < mu_s = 0.6
    sim, ids = BODIES[body](th)
    x0 = sim.positions()[ids]
    sim.step(5000)  # 1 s
    x = sim.positions()[ids]
    assert np.array_equal(x[:, :2], x0[:, :2]), np.abs(x - x0).max()  # not a bit of creep
    assert np.max(np.abs(sim.velocities()[ids])) < 1e-9
    sim.close()


@pytest.mark.parametrize("body", BODIES)
def test_slides_just_above_mu_s_at_g_sin_minus_mu_k_cos(body):
    th = np.arctan(0.62)
    sim, ids = BODIES[body](th)
    ts, xs = [], []
    for _ in range(40):
        sim.step(25)
        ts.append(sim.time)
        xs.append(sim.positions()[ids, 0].mean())
    a = 2 * np.polyfit(ts, xs, 2)[0]
    expect = G * (np.sin(th) - MU_K * np.cos(th))
    assert abs(a - expect) / expect < 0.02, (a, expect)
    sim.close()


def test_a_slowly_growing_pull_starts_the_body_at_mu_s_n():
    """A mass on a flat ground pulled by a soft horizontal spring whose far end (a fixed driver
    mass) moves at constant speed: the pull grows by 0.1 % of mu_s N per driver move. The mass
    must not move before the pull reaches mu_s N and must move within 2 % above it."""
    m, k_spring, dt = 0.01, 10.0, 2e-4
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -G))
    z = -m * G / K_GROUND
    i = b.add_mass((0.0, 0.0, z), mass=m)
    driver = b.add_mass((0.05, 0.0, z), mass=1.0, fixed=True)
    b.add_link(i, driver, tc.ViscoElastic(stiffness=k_spring))  # rest length 5 cm
    b.add_ground(height=0.0, stiffness=K_GROUND, damping=2.0, friction=tc.DryFriction(MU_S, MU_K), radius=0.0)
    sim = b.finalize(dt=dt, precision="f64")
    limit = MU_S * m * G
    x_start = sim.positions()[i, 0]
    pulls = 0.7 * limit + 1e-3 * limit * np.arange(500)  # 0.7 to 1.0 mu_s N and on
    moved_at = None
    for f in pulls:
        x = sim.positions()
        x[driver, 0] = 0.05 + x_start + f / k_spring
        sim.set_positions(x, previous=sim.previous_positions())
        sim.step(5)
        if sim.positions()[i, 0] != x_start:
            moved_at = f
            break
    assert moved_at is not None, "the pull never started the mass"
    assert abs(moved_at - limit) / limit < 0.02, moved_at / limit
    sim.close()
