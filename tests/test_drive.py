"""Driven masses (SceneBuilder.drive, tc.Sinusoid, tc.Samples) and the shaking table
(SceneBuilder.shake, environment.shaker)."""

import math
import textwrap

import numpy as np
import pytest

import tcement as tc

G = 9.81


def test_a_driven_mass_follows_its_motion_at_every_step():
    sine = tc.Sinusoid(amplitude=(0.01, -0.02, 0.005), frequency=7.0, phase=0.3, start=0.01, ramp=0.02)
    table = tc.Samples(times=(0.0, 0.01, 0.03), displacements=((0, 0, 0), (0.002, 0, 0), (0.002, 0.004, -0.001)))
    b = tc.SceneBuilder()
    a = b.add_mass((0.1, 0.2, 0.3), 1.0)
    c = b.add_mass((-0.1, 0.0, 0.05), 1.0)
    e = b.add_mass((0.3, 0.0, 0.05), 1.0)
    free = b.add_mass((0.0, 0.0, 1.0), 1.0)
    burst = tc.Sinusoid(amplitude=(0.0, 0.0, 0.01), frequency=40.0, start=0.005, ramp=0.01, duration=0.025)
    both = burst + table
    b.drive([a], sine)
    b.drive([c], table)
    b.drive([e], both)
    with pytest.raises(ValueError, match="already driven"):
        b.drive([a, free], table)
    dt = 1e-4
    sim = b.finalize(dt=dt, precision="f64", execution="serial", threads=1)
    x0 = b.positions()
    for n in range(1, 8):
        sim.step(53)
        t = sim.time
        x, v = sim.positions(), sim.velocities()
        for i, m in ((a, sine), (c, table), (e, both)):
            np.testing.assert_allclose(x[i], x0[i] + m.displacement(t), rtol=0, atol=1e-12)
            np.testing.assert_allclose(v[i] * dt, m.displacement(t) - m.displacement(t - dt), rtol=0, atol=1e-12)
        assert x[free, 2] < 1.0  # the free mass falls
    assert np.all(sine.displacement([0.0, 0.0099]) == 0.0)  # nothing before start
    assert np.all(burst.displacement([0.0049, 0.0301, 0.05]) == 0.0)  # nor after the end
    np.testing.assert_allclose(burst.envelope([0.01, 0.02, 0.025]), [0.5, 1.0, 0.5])
    np.testing.assert_allclose(sine.displacement(0.02), 0.5 * np.sin(2 * math.pi * 7.0 * 0.01 + 0.3)
                               * np.array(sine.amplitude))  # half-way up the ramp


def piston(broad_phase):
    """A driven mass sweeping through a row of resting masses: the contacts must follow it."""
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    p = b.add_mass((0.0, 0.0, 0.0), 1.0)
    for k in range(4):
        b.add_mass((0.05 + 0.03 * k, 0.001 * k, 0.0), 0.01)
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=500.0, threshold=0.02, damping=0.01),
                        broad_phase=broad_phase)
    b.drive([p], tc.Samples(times=(0.0, 0.2), displacements=((0, 0, 0), (0.2, 0, 0))))
    sim = b.finalize(dt=1e-4, execution="serial", threads=1)
    sim.step(2000)
    return sim.positions()


def test_contacts_follow_a_driven_mass_as_a_brute_force_scan_does():
    grid, brute = piston("grid"), piston("brute")
    assert np.array_equal(grid, brute)
    assert grid[1, 0] > 0.1 + 0.01  # the first mass was pushed ahead of the piston (at 0.1 m now)


def table_scene(shaker):
    """A ground with strong friction; a cube held at its bottom (a foundation), a cube on
    springs (a sprung foundation) and a loose cube resting on the ground."""
    b = tc.SceneBuilder(gravity=(0, 0, -G))
    cube = tc.atoms.cube(mesh=0.01, mass=0.01, stiffness=2e4, damping=0.2)
    held = b.add_atom(cube, position=(0.0, 0.0, 0.0))
    sprung = b.add_atom(cube, position=(0.05, 0.0, 0.0))
    loose = b.add_atom(cube, position=(0.1, 0.0, 0.0))
    gid = b.add_ground(stiffness=2e4, damping=5.0, friction=tc.DryFriction(static=2.0, kinetic=1.5), radius=0.0)
    bottom = {a: b.atom_masses(a)[b.positions()[b.atom_masses(a), 2] < 1e-6] for a in (held, sprung)}
    b.fasten(bottom[held])
    b.fasten(bottom[sprung], stiffness=5e3, damping=1.0)
    if shaker is not None:
        b.shake(shaker)
    sim = b.finalize(dt=1e-4, precision="f64", execution="serial", threads=1)
    return sim, b, gid, bottom[held], b.atom_masses(sprung), b.atom_masses(loose)


def test_the_shaking_table_moves_the_ground_and_the_foundations_together():
    shaker = tc.Sinusoid(amplitude=(0.004, 0.002, 0.001), frequency=3.0, start=0.05, ramp=1.0 / 6.0)
    sim, b, gid, held, sprung, loose = table_scene(shaker)
    x0 = sim.positions()
    sim.step(500)  # settle on the ground before the shaking starts
    rest = sim.positions()
    assert np.array_equal(rest[held], x0[held]) and np.array_equal(rest[gid], x0[gid])
    worst = {"held": 0.0, "ground": 0.0, "sprung": 0.0, "loose": 0.0}
    for _ in range(12):
        sim.step(250)
        p = shaker.displacement(sim.time)
        x = sim.positions()
        worst["held"] = max(worst["held"], np.abs(x[held] - (x0[held] + p)).max())
        worst["ground"] = max(worst["ground"], np.abs(x[gid] - (x0[gid] + p)).max())
        # the cubes on the table move with it (they stick: the table's acceleration, at most
        # (2 pi 3)^2 * 4.6 mm = 1.6 m/s^2, is far under mu g; the ramp lasts half a period, so
        # the table's velocity does not jump at its end)
        worst["sprung"] = max(worst["sprung"], np.abs(x[sprung].mean(0) - (rest[sprung].mean(0) + p)).max())
        worst["loose"] = max(worst["loose"], np.abs(x[loose].mean(0) - (rest[loose].mean(0) + p)).max())
    assert worst["held"] < 1e-12 and worst["ground"] < 1e-12, worst
    assert worst["sprung"] < 2e-5 and worst["loose"] < 2e-5, worst  # within 0.5 % of the 4.6 mm motion
    assert np.abs(shaker.displacement(sim.time)).max() > 1e-3  # and the table did move


def test_a_loose_cube_stays_where_it_was_on_a_table_without_friction():
    """Without friction the ground's horizontal motion does not carry anything along."""
    shaker = tc.Sinusoid(amplitude=(0.004, 0.0, 0.0), frequency=3.0, start=0.0, ramp=0.05)
    b = tc.SceneBuilder(gravity=(0, 0, -G))
    cube = tc.atoms.cube(mesh=0.01, mass=0.01, stiffness=3000.0, damping=0.05)
    a = b.add_atom(cube, position=(0.0, 0.0, 0.0))
    b.add_ground(stiffness=2e4, damping=2.0, radius=0.0)
    b.shake(shaker)
    sim = b.finalize(dt=1e-4, precision="f64", execution="serial", threads=1)
    x0 = sim.positions()[b.atom_masses(a)].mean(0)
    sim.step(2500)
    assert abs(shaker.displacement(sim.time)[0]) > 1e-3
    assert abs(sim.positions()[b.atom_masses(a)].mean(0)[0] - x0[0]) < 1e-9


WALL = """
scene:
  walls:
    - atom: {type: lego, mesh: 0.02, mass: 0.01, stiffness: 20000, damping: 1.0, prestress: 0.01}
      rows: 2
      per_row: 2
      position: [0.0, 0.0, 0.0099]
cement: {stiffness: 10000, damping: 0.5, peak_ratio: 1.02, break_ratio: 1.06, free_ratio: 1.09,
         repulsion_stiffness: 200, contact_distance: 0.021}
environment:
  ground: {stiffness: 2000, damping: 30.0}
  friction: {static: 0.9, kinetic: 0.8}
  foundations: {groups: [wall0.row0], anchor: bottom}
  collisions: {stiffness: 10000, damping: 0.5}
  SHAKER
simulation: {dt: 1.25e-4, duration: 0.05, steps_per_launch: 3}
"""


def wall(tmp_path, shaker: str):
    p = tmp_path / f"wall{len(shaker)}.yaml"
    p.write_text(textwrap.dedent(WALL).replace("SHAKER", shaker))
    return tc.build_scene(tc.load_config(p), threads=1)


def test_a_fastened_wall_on_a_table_that_does_not_shake_runs_as_without_one(tmp_path):
    plain = wall(tmp_path, "")
    still = wall(tmp_path, "shaker: {amplitude: [0, 0, 0], frequency: 4.0}")
    assert still.model.has_drive and not plain.model.has_drive
    x0 = plain.positions()
    for sim in (plain, still):
        sim.step(400)
    assert np.array_equal(plain.positions(), still.positions())
    assert np.array_equal(plain.velocities(), still.velocities())  # the held foundations' too
    assert np.array_equal(plain.link_states(), still.link_states())
    assert np.abs(plain.positions() - x0).max() > 1e-5  # the wall did move under its weight
