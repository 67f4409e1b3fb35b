"""The step kernels against the float64 numpy reference (tcement/reference.py) on random link
networks in f64 and f32; fused and single launches agree; runs are bit-identical across processes
and thread counts; coincident masses give no NaN; a blow-up names its step and mass; bad input
is refused with ValueError."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import tcement as tc
from tcement import reference

from random_scenes import random_masses_and_pairs


def mixed_network(rng, n=40, nl=160, with_cement=True):
    """Random network holding every link type, a few fixed masses, gravity and a medium."""
    b = tc.SceneBuilder(gravity=(0.3, -0.2, -9.81), medium_damping=0.01)
    x, pairs = random_masses_and_pairs(b, rng, n, nl, fixed=3)
    groups = np.array_split(rng.permutation(len(pairs)), 4 if with_cement else 3)
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    p = pairs[groups[0]]
    b.add_links(p, tc.ViscoElastic(stiffness=rng.uniform(10, 100, len(p)), damping=rng.uniform(0, 0.5, len(p))),
                rest_lengths=d[groups[0]] * rng.uniform(0.8, 1.2, len(p)))
    p = pairs[groups[1]]
    b.add_links(p, tc.Buffer(stiffness=rng.uniform(10, 100, len(p)), threshold=d[groups[1]] * rng.uniform(0.7, 1.3, len(p))))
    p = pairs[groups[2]]
    b.add_links(p, tc.ViscoElasticBuffer(stiffness=50.0, threshold=d[groups[2]] * rng.uniform(0.7, 1.3, len(p)),
                                         damping=rng.uniform(0, 0.5, len(p))))
    if with_cement:
        p = pairs[groups[3]]
        # rest lengths spread so that links sit in every zone of the profile (1, 2 rising,
        # 2 falling, 3, 4)
        b.add_links(p, tc.Cement(stiffness=80.0, damping=0.2, peak_ratio=1.05, break_ratio=1.15, free_ratio=1.3),
                    rest_lengths=d[groups[3]] / rng.uniform(0.8, 1.4, len(p)))
    return b


@pytest.mark.parametrize("precision,tol", [("f64", 1e-12), ("f32", 1e-5)])
def test_step_matches_numpy_reference(precision, tol):
    rng = np.random.default_rng(11)
    b = mixed_network(rng)
    x = b.positions()
    v = rng.normal(0, 0.3, x.shape)
    v[b.fixed()] = 0
    dt = 0.02  # large on purpose: T^2 F/m comparable to the positions (no cancellation)
    sim = b.finalize(dt=dt, precision=precision, check_stability=False)
    sim.set_velocities(v)
    x0 = sim.positions()
    xp0 = sim.previous_positions()
    table = sim.model.links
    state = np.zeros(table.count, np.int32)
    for _ in range(3):
        sim.step(1)
        xr, state = reference.step(x0, xp0, b.masses(), b.fixed(), table, dt,
                                   gravity=b.gravity, medium=b.medium_damping, state=state)
        got = sim.positions()
        dref = xr - (2 * x0 - xp0)
        dgot = got - (2 * x0 - xp0)
        err = np.max(np.abs(dgot - dref)) / np.max(np.abs(dref))
        assert err < tol, err
        assert np.array_equal(sim.link_states(), state)
        x0, xp0 = got, x0
    assert 0 < state.sum() < len(state)  # some cement broke on the way, some did not


def test_fused_and_single_steps_agree():
    rng = np.random.default_rng(5)
    b = mixed_network(rng)
    sims = [b.finalize(dt=1e-3, precision="f64", check_stability=False, steps_per_launch=s) for s in (3, 9)]
    sims[0].step(7)
    sims[0].step(20)
    sims[1].step(27)
    assert np.array_equal(sims[0].positions(), sims[1].positions())


SCRIPT = textwrap.dedent("""
    import sys, numpy as np, tcement as tc
    sys.path.insert(0, {tests!r})
    from test_solver import mixed_network
    b = mixed_network(np.random.default_rng(7), n=400, nl=2400)
    sim = b.finalize(dt=2e-4, precision=sys.argv[1], threads=int(sys.argv[2]), check_stability=False,
                     execution=sys.argv[4])
    want = sys.argv[4] if sys.argv[4] != "auto" else ("serial" if sys.argv[2] == "1" else "parallel")
    assert sim.execution["mode"] == want, sim.execution
    sim.step(10_000)
    np.save(sys.argv[3], np.concatenate([sim.positions(), sim.previous_positions()]))
""")


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_determinism_runs_and_threads(tmp_path, precision):
    import os
    script = tmp_path / "run.py"
    script.write_text(SCRIPT.format(tests=os.path.dirname(__file__)))
    outs = []
    # parallel on 2 threads twice, serial (threads=1), parallel on 1 thread
    for k, (threads, execution) in enumerate(((2, "auto"), (2, "auto"), (1, "auto"), (1, "parallel"))):
        out = tmp_path / f"x{k}.npy"
        subprocess.run([sys.executable, str(script), precision, str(threads), str(out), execution], check=True,
                       capture_output=True)
        outs.append(np.load(out))
    assert np.all(np.isfinite(outs[0]))
    assert np.array_equal(outs[0], outs[1])  # two runs in a row
    assert np.array_equal(outs[0], outs[2])  # parallel on 2 threads vs serial
    assert np.array_equal(outs[0], outs[3])  # 2 threads vs 1 thread, both parallel


def test_coincident_masses_no_nan():
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    b.add_mass((0.0, 0.0, 0.0), mass=0.1)
    b.add_mass((0.0, 0.0, 0.0), mass=0.1)
    b.add_mass((0.0, 0.0, 0.1), mass=0.1)
    b.add_link(0, 1, tc.ViscoElasticBuffer(stiffness=100.0, threshold=0.05, damping=0.1))
    b.add_link(0, 1, tc.Cement(stiffness=100.0), rest_length=0.01)
    b.add_link(1, 2, tc.ViscoElastic(stiffness=100.0, damping=0.1), rest_length=0.05)
    sim = b.finalize(dt=1e-4, precision="f64")
    sim.step(2000)
    assert np.all(np.isfinite(sim.positions()))
    assert np.isfinite(sim.energy()["total"])


def test_blowup_is_reported_with_step_and_mass():
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    b.add_mass((0.0, 0.0, 0.0), mass=1.0, fixed=True)
    b.add_mass((1.0, 0.0, 0.0), mass=1e-3)
    b.add_link(0, 1, tc.ViscoElastic(stiffness=1e6), rest_length=0.9)
    sim = b.finalize(dt=1e-3, precision="f64", check_stability=False)
    with pytest.raises(tc.SimulationBlowUp, match=r"step \d+ .*mass 1"):
        sim.step(10_000)


@pytest.mark.parametrize("call,match", [
    (lambda b: b.add_mass((0, 0, 0), mass=-1.0), "mass"),
    (lambda b: b.add_mass((0, 0, np.nan), mass=1.0), "finite"),
    (lambda b: b.add_link(0, 7, tc.ViscoElastic(stiffness=1.0)), "missing mass"),
    (lambda b: b.add_link(0, 2, tc.ViscoElastic(stiffness=1.0)), "rest length"),
    (lambda b: b.add_link(0, 1, tc.ViscoElastic(stiffness=-5.0)), "stiffness"),
    (lambda b: b.add_link(0, 1, tc.Buffer(stiffness=1.0, threshold=0.0)), "threshold"),
    (lambda b: b.add_link(0, 0, tc.ViscoElastic(stiffness=1.0)), "itself"),
    (lambda b: b.finalize(dt=-1.0), "dt"),
    (lambda b: b.finalize(dt=1e-4, precision="f16"), "precision"),
])
def test_bad_input_raises_value_error(call, match):
    b = tc.SceneBuilder()
    b.add_mass((0, 0, 0), mass=1.0)
    b.add_mass((1, 0, 0), mass=1.0)
    b.add_mass((0, 0, 0), mass=1.0)  # coincides with mass 0
    with pytest.raises(ValueError, match=match):
        call(b)
