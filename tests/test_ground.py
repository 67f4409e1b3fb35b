"""The ground (environment/ground.py): dry friction against closed forms (a sliding block
decelerates at mu_k g, a block on a slope sticks below its friction angle), a 2 m drop does not tunnel,
a stack comes to rest, foundation springs hold."""

import numpy as np
import pytest

import tcement as tc

G = 9.81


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
