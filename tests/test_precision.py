"""f32 keeps its physics: falls, pendulum swings, an oscillator far from the origin and a block
resting on the ground agree with f64 (and with the closed forms) at T, T/2 and T/4.

These are the hard cases of the paper's position Verlet in single precision: its textbook form
``2X(n) - X(n-1) + T^2 F/m`` adds a per-step gravity of ~1e-7 m to positions whose f32 rounding
step is of the same size, so falls ran up to 22 % wrong and stopped at T/2 (a 2 m fall, a pendulum
1 m up). The solver's summed form on anchored offsets (:class:`tcement.model.State`) must hold
every one of these cases to 0.5 % of f64.
"""

import numpy as np
import pytest

import tcement as tc
from tcement.accuracy import (HEIGHTS, PIVOTS, fall_scene, oscillator_scene, pendulum_scene,
                              resting_scene)

STEPS = (1e-4, 5e-5, 2.5e-5)


def _run(builder_fn, dt, precision, duration, anchors="shared", **kw):
    b, info = builder_fn(**kw)
    sim = b.finalize(dt=dt, precision=precision, execution="serial", anchors=anchors)
    sim.step(int(round(duration / dt)))
    x = sim.positions()
    sim.close()
    return x, info


@pytest.mark.parametrize("dt", STEPS, ids=["T", "T/2", "T/4"])
def test_falls_match_f64(dt):
    """0.1 s falls from rest from 0.1, 0.5, 2 and 10 m: the distance fallen in f32 within 0.5 %
    of f64's (before the summed form: -1.2 % to +21.6 %, and nothing fell from 2 m at T/2)."""
    x32, info = _run(fall_scene, dt, "f32", 0.1)
    x64, _ = _run(fall_scene, dt, "f64", 0.1)
    ids = info["masses"]
    h = np.asarray(HEIGHTS)
    fell32 = h - x32[ids, 2]
    fell64 = h - x64[ids, 2]
    # f64 against the closed form of the discrete scheme from rest: g T^2 n (n+1) / 2
    n = round(0.1 / dt)
    assert np.allclose(fell64, 9.81 * dt * dt * n * (n + 1) / 2, rtol=1e-9)
    assert np.all(np.abs(fell32 / fell64 - 1.0) < 5e-3), dict(zip(HEIGHTS, fell32 / fell64 - 1.0))


@pytest.mark.parametrize("dt", STEPS, ids=["T", "T/2", "T/4"])
def test_pendulum_swings_match_f64(dt):
    """Pendulums (0.5 m rod, 5 kg bob, released at 60 degrees) with pivots 0.5 to 5 m up: after
    0.2 s each f32 bob is within 0.5 % of its path length from the f64 bob (before: at T/2 the
    pendulum 1 m up did not move at all)."""
    x32, info = _run(pendulum_scene, dt, "f32", 0.2)
    x64, _ = _run(pendulum_scene, dt, "f64", 0.2)
    bobs, start = info["bobs"], info["bob_start"]
    moved = np.linalg.norm(x64[bobs] - start, axis=1)
    assert np.all(moved > 0.1)  # each bob swung ~16 cm in f64
    err = np.linalg.norm(x32[bobs] - x64[bobs], axis=1) / moved
    assert np.all(err < 5e-3), dict(zip(PIVOTS, err))


def test_oscillator_far_from_origin():
    """A 1 mm oscillation of a mass 10 m from the origin, 20,000 steps: f32 stays within 1 um of
    f64 (85 um off in the textbook form; 43 um with the summed form on absolute positions, in a
    numpy model of the f32 arithmetic). The shared anchor at the scene's centre does it."""
    x32, info = _run(oscillator_scene, 1e-4, "f32", 2.0)
    x64, _ = _run(oscillator_scene, 1e-4, "f64", 2.0)
    m = info["mass"]
    assert np.abs(x64[m, 0] - info["rest_x"]) < 1.5e-3
    assert np.linalg.norm(x32[m] - x64[m]) < 1e-6


def _two_oscillators(anchors):
    """The oscillator 10 m out and a far mass at the origin: the scene's centre is 5 m from both,
    so only per-mass anchors keep the link vector precise."""
    b, info = oscillator_scene()
    b.add_mass((0.0, 0.0, 0.0), mass=1.0, fixed=True)
    return b, info


@pytest.mark.parametrize("anchors,tol", [("per_mass", 1e-6), ("shared", 3e-4)])
def test_per_mass_anchors_for_objects_far_apart(anchors, tol):
    """Two objects 10 m apart: with per-mass anchors f32 stays within 1 um of f64; with the shared
    anchor it is back to the precision of positions 5 m from the anchor (the documented trade)."""
    got = {}
    for prec in ("f32", "f64"):
        b, info = _two_oscillators(anchors)
        sim = b.finalize(dt=1e-4, precision=prec, execution="serial", anchors=anchors)
        sim.step(20000)
        got[prec] = sim.positions()[info["mass"]]
        sim.close()
    err = np.linalg.norm(got["f32"] - got["f64"])
    assert err < tol, err
    if anchors == "shared":
        assert err > 1e-6  # the shared anchor really is the weaker choice here


@pytest.mark.parametrize("precision", ["f32", "f64"])
@pytest.mark.parametrize("dt", [1e-4, 5e-5], ids=["T", "T/2"])
def test_block_rests_at_its_sink(precision, dt):
    """A block of 8 masses settles on the ground bumper: each mass sinks m g / k below its
    contact height (closed form of the static balance), within 0.5 %."""
    b, info = resting_scene()
    sim = b.finalize(dt=dt, precision=precision, execution="serial")
    sim.step(int(round(1.5 / dt)))
    z = sim.positions()[info["masses"], 2]
    sink = info["contact_height"] - z
    assert np.allclose(sink, info["sink"], rtol=5e-3), (sink, info["sink"])
    # at rest: what is left is rounding noise (f32 offsets ~0.5 m from the shared anchor: a link
    # vector's rounding step is 6e-8 m); the textbook form left 7e-4 m/s here
    assert np.abs(sim.velocities()[info["masses"]]).max() < 3e-4
    sim.close()


def test_velocities_are_the_stored_displacement():
    """sim.velocities() = D(n)/T and previous_positions() = X(n) - D(n) keep their meaning: after a
    fall from rest the speed is g T n (the discrete scheme's exact value) in f64, and set_positions
    with explicit previous positions gives back those positions and their difference."""
    b, info = fall_scene()
    sim = b.finalize(dt=1e-4, precision="f64", execution="serial")
    sim.step(500)
    v = sim.velocities()[info["masses"], 2]
    assert np.allclose(v, -9.81 * 1e-4 * 500, rtol=1e-12)
    x = sim.positions() + 0.25
    xp = x - 1e-3
    sim.set_positions(x, previous=xp)
    assert np.array_equal(sim.positions(), x)
    assert np.allclose(sim.previous_positions(), xp, rtol=0, atol=1e-15)
    assert np.allclose(sim.velocities(), 1e-3 / 1e-4, rtol=1e-12)
    sim.close()
