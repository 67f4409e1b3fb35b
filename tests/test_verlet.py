"""The integrator (the summed position Verlet of solver.py and step_funcs.py) against closed
forms: a mass on a spring (the discrete solution, second-order convergence, period, damped
decay), exact free fall, momentum of a free two-mass spring, bounded energy of an undamped
network, buffer bounces and restitution."""

import numpy as np
import pytest

import tcement as tc

from random_scenes import random_masses_and_pairs

G0 = np.zeros(3)


def oscillator(k=100.0, m=0.1, z=0.0, dt=1e-3, a=0.01, precision="f64"):
    """Mass on a spring to a fixed mass, along x, no gravity, displaced by a."""
    b = tc.SceneBuilder(gravity=G0)
    j = b.add_mass((0.0, 0.0, 0.0), mass=1.0, fixed=True)
    i = b.add_mass((1.0, 0.0, 0.0), mass=m)
    b.add_link(i, j, tc.ViscoElastic(stiffness=k, damping=z))  # rest length 1
    b.set_positions([i], [[1.0 + a, 0.0, 0.0]])
    return b.finalize(dt=dt, precision=precision, steps_per_launch=9), i


def trajectory(sim, i, nsteps, every=1):
    out = [sim.positions()[i, 0]]
    for _ in range(nsteps // every):
        sim.step(every)
        out.append(sim.positions()[i, 0])
    return np.array(out)


def test_oscillator_matches_discrete_closed_form():
    # X(n+1) = (2 - K) X(n) - X(n-1) has the exact solution a*cos(w~ n T)/... with
    # cos(w~ T) = 1 - K/2; with X(-1) = X(0) the solution is a cos(w~ (n + 1/2) T) / cos(w~ T / 2).
    k, m, dt, a = 100.0, 0.1, 1e-3, 0.01
    sim, i = oscillator(k, m, dt=dt, a=a)
    x = trajectory(sim, i, 2000) - 1.0
    K = k * dt * dt / m
    wt = np.arccos(1 - K / 2)
    n = np.arange(len(x))
    exact = a * np.cos(wt * (n + 0.5)) / np.cos(wt / 2)
    # Round-off (eps ~ 1e-16 on positions ~ 1 m) accumulates linearly in n in this marginally
    # stable recursion: after 2000 steps it is ~ 1e-10 m; the T^2 truncation error is 1e5 larger.
    assert np.max(np.abs(x - exact)) < 1e-9


def test_oscillator_second_order_convergence():
    """Start on the exact trajectory (X(-1) = x(-T)); max error over 1 s falls as T^2."""
    k, m, a = 100.0, 0.1, 0.01
    w = np.sqrt(k / m)
    errs = []
    dts = [2e-3, 1e-3, 5e-4, 2.5e-4]
    for dt in dts:
        sim, i = oscillator(k, m, dt=dt, a=a)
        x0 = sim.positions()
        xp = x0.copy()
        xp[i, 0] = 1.0 + a * np.cos(-w * dt)
        sim.set_positions(x0, previous=xp)
        nsteps = int(round(1.0 / dt))
        x = trajectory(sim, i, nsteps) - 1.0
        t = np.arange(len(x)) * dt
        errs.append(np.max(np.abs(x - a * np.cos(w * t))))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(np.abs(ratios - 4.0) < 0.4), (errs, ratios)


def test_period_and_amplitude_against_continuous():
    k, m, dt, a = 100.0, 0.1, 2e-4, 0.01
    w = np.sqrt(k / m)
    sim, i = oscillator(k, m, dt=dt, a=a)
    x = trajectory(sim, i, int(2.0 / dt)) - 1.0
    # period from interpolated upward zero crossings
    s = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    tc_ = (s + (-x[s]) / (x[s + 1] - x[s])) * dt
    period = np.mean(np.diff(tc_))
    assert abs(period - 2 * np.pi / w) / (2 * np.pi / w) < 1e-4
    assert abs(np.max(np.abs(x)) - a) / a < 1e-4


def test_damped_oscillator_decay_rate():
    """Characteristic roots of x(n+1) = (2 - K - Z) x(n) - (1 - Z) x(n-1): |r|^2 = 1 - Z."""
    k, m, z, dt, a = 100.0, 0.1, 0.05, 1e-3, 0.01
    sim, i = oscillator(k, m, z=z, dt=dt, a=a)
    x = trajectory(sim, i, 3000) - 1.0
    K, Z = k * dt * dt / m, z * dt / m
    r = np.roots([1.0, -(2 - K - Z), 1 - Z])
    # fit x(n) = c r^n + conj from the first two samples, compare everything
    A = np.array([[1, 1], [r[0], r[1]]])
    c = np.linalg.solve(A, np.array([x[0], x[1]], dtype=complex))
    n = np.arange(len(x))
    exact = np.real(c[0] * r[0] ** n + c[1] * r[1] ** n)
    assert np.max(np.abs(x - exact)) < 1e-9  # round-off only, as above
    # and the decay rate is the continuous z/(2m) to first order in T
    rate_discrete = -np.log(abs(r[0])) / dt
    rate_cont = z / (2 * m)
    assert abs(rate_discrete - rate_cont) / rate_cont < 2 * Z
    # measured envelope: peaks decay at rate_discrete
    peaks = np.nonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]))[0] + 1
    fit = np.polyfit(peaks * dt, np.log(x[peaks]), 1)
    assert abs(-fit[0] - rate_discrete) / rate_discrete < 0.01


def test_free_fall_exact():
    g = np.array([0.0, 0.0, -9.81])
    b = tc.SceneBuilder(gravity=g)
    v0 = np.array([0.3, -0.2, 1.5])
    b.add_mass((0.0, 0.0, 10.0), mass=0.5, velocity=v0)
    dt = 1e-3
    sim = b.finalize(dt=dt, precision="f64")
    n = 1234
    sim.step(n)
    # Discrete: X(n) = X0 + v0 n T + g T^2 n (n + 1) / 2 (backward-difference start)
    expect = np.array([0.0, 0.0, 10.0]) + v0 * n * dt + g * dt * dt * n * (n + 1) / 2
    assert np.allclose(sim.positions()[0], expect, rtol=0, atol=n * n * 2.2e-16 * 10.0)  # round-off: n^2 eps |x|
    # and it is the continuous parabola up to the start offset g T t / 2
    t = n * dt
    cont = np.array([0.0, 0.0, 10.0]) + v0 * t + 0.5 * g * t * t
    assert np.allclose(sim.positions()[0], cont, atol=0.5 * 9.81 * dt * t * 1.0001)


def test_two_mass_spring_free_flight_momentum():
    g = np.array([0.0, 0.0, -9.81])
    b = tc.SceneBuilder(gravity=g)
    m = np.array([0.2, 0.7])
    x = np.array([[0.0, 0.0, 5.0], [0.3, 0.1, 5.2]])
    v = np.array([[1.0, 0.0, 2.0], [-0.5, 0.3, 0.0]])
    b.add_masses(x, m, velocities=v)
    b.add_link(0, 1, tc.ViscoElastic(stiffness=500.0, damping=0.3), rest_length=0.25)
    dt = 1e-4
    sim = b.finalize(dt=dt, precision="f64")
    p0 = (m[:, None] * v).sum(0)
    n = 5000
    sim.step(n)
    t = n * dt
    xs = sim.positions()
    com = (m[:, None] * xs).sum(0) / m.sum()
    com0 = (m[:, None] * x).sum(0) / m.sum()
    expect = com0 + p0 / m.sum() * t + g * dt * dt * n * (n + 1) / 2
    assert np.allclose(com, expect, atol=1e-10)
    p = (m[:, None] * sim.velocities()).sum(0)
    assert np.allclose(p, p0 + m.sum() * g * t, atol=1e-9)


def random_network(rng, n=30, nl=90, k=(50.0, 500.0), z=0.0, mass=(0.05, 0.2), fixed=0):
    b = tc.SceneBuilder(gravity=G0)
    x, pairs = random_masses_and_pairs(b, rng, n, nl, mass=mass, fixed=fixed)
    kk = rng.uniform(*k, len(pairs))
    b.add_links(pairs, tc.ViscoElastic(stiffness=kk, damping=z))
    return b, x


def test_undamped_network_energy_bounded():
    rng = np.random.default_rng(3)
    b, x = random_network(rng)
    # perturb the positions so the springs start stretched
    b.set_positions(np.arange(len(x)), x + rng.normal(0, 0.02, x.shape))
    sim0 = b.finalize(dt=1e-4, precision="f64", check_stability=False)
    dt = 0.5 * sim0.max_stable_dt()
    sim0.close()
    sim = b.finalize(dt=dt, precision="f64")
    e = []
    for _ in range(100):
        sim.step(1000)
        e.append(sim.energy()["total"])
    e = np.array(e)
    e0 = e[0]
    assert np.max(np.abs(e - e0)) / e0 < 0.05
    # no drift: the mean of the last tenth equals the mean of the first tenth
    assert abs(e[-10:].mean() - e[:10].mean()) / e0 < 0.01
    assert sim.steps == 100_000


def drop_on_buffer(v0, z=0.0, k=1e4, m=0.1, dt=None, gravity=False, h=0.2):
    g = np.array([0.0, 0.0, -9.81]) if gravity else G0
    b = tc.SceneBuilder(gravity=g)
    base = b.add_mass((0.0, 0.0, 0.0), mass=1.0, fixed=True)
    i = b.add_mass((0.0, 0.0, 0.05 + h), mass=m, velocity=(0.0, 0.0, -v0))
    if z > 0:
        b.add_link(i, base, tc.ViscoElasticBuffer(stiffness=k, threshold=0.05, damping=z))
    else:
        b.add_link(i, base, tc.Buffer(stiffness=k, threshold=0.05))
    dt = dt or 1e-4
    return b.finalize(dt=dt, precision="f64"), i


def test_elastic_buffer_bounce_height():
    """Dropped from h onto an elastic buffer it rebounds to h. The force is continuous at the
    threshold, so the only error is the O((wT)^2) energy error of Verlet during the contact:
    we allow (w T)^2 relative, w = sqrt(k/m)."""
    k, m, dt, h = 1e4, 0.1, 1e-4, 0.2
    sim, i = drop_on_buffer(0.0, k=k, m=m, dt=dt, gravity=True, h=h)
    z = []
    for _ in range(1200):
        sim.step(10)
        z.append(sim.positions()[i, 2])
    z = np.array(z)
    low = np.argmin(z)
    top = z[low:].max() - 0.05
    tol = (np.sqrt(k / m) * dt) ** 2
    assert abs(top - h) / h < tol, (top, h, tol)


def test_viscous_buffer_restitution():
    """A spring-dashpot contact that ends at the threshold lasts half a damped period: exit speed
    ratio e = exp(-zeta*pi/sqrt(1-zeta^2)). The backward-difference damping term is first order in
    T, so we allow 5*zeta*w*T relative."""
    k, m, z, dt, v0 = 1e4, 0.1, 6.0, 2e-5, 1.0
    zeta = z / (2 * np.sqrt(k * m))
    e_pred = np.exp(-zeta * np.pi / np.sqrt(1 - zeta ** 2))
    sim, i = drop_on_buffer(v0, z=z, k=k, m=m, dt=dt, gravity=False, h=0.01)
    sim.step(int(0.05 / dt))
    v_out = sim.velocities()[i, 2]
    tol = 5 * zeta * np.sqrt(k / m) * dt
    assert v_out > 0
    assert abs(v_out / v0 - e_pred) / e_pred < tol, (v_out / v0, e_pred, tol)
