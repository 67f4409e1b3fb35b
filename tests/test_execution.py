"""The execution choice (tcement.execution): measured at ``finalize`` when neither ``threads`` nor
``execution`` decides it, and kept in-process by scene shape, which includes the steps per launch."""

import numpy as np

import tcement as tc
from tcement import execution


def test_a_finalize_with_other_substeps_measures_the_choice_afresh(monkeypatch):
    """The cost of a step depends on ``substeps`` (steps fused in one launch), so a second finalize
    of the same scene with another ``substeps`` times the kernels again; one with the first
    ``substeps`` again reuses the first choice without timing anything. Timing leaves the state
    as it was given: stepping then gives the bits of the scene that was not timed."""
    monkeypatch.setattr(execution, "_CHOICES", {})  # nothing measured earlier in this process counts
    timed = []
    orig = execution._time_per_step

    def spy(solver, state, snap, unit):
        timed.append((solver.execution, unit))
        return orig(solver, state, snap, unit)

    monkeypatch.setattr(execution, "_time_per_step", spy)
    b = tc.SceneBuilder()
    b.add_atom(tc.atoms.cube(mesh=0.02), position=(0.0, 0.0, 0.011))
    sims, counts = [], []
    for substeps in (3, 5, 3):
        sims.append(b.finalize(dt=1e-4, substeps=substeps))
        counts.append(len(timed))
    first, second, third = (s.execution for s in sims)
    assert counts[0] >= 1 and ("serial", 3) in timed[:counts[0]], timed
    assert counts[1] > counts[0] and ("serial", 5) in timed[counts[0]:counts[1]], timed
    assert "earlier in this process" not in second["reason"] and "serial_us_per_step" in second, second
    assert counts[2] == counts[1], timed  # the same shape and substeps: the first measurement
    assert third["mode"] == first["mode"] and "earlier in this process" in third["reason"], third
    assert third["serial_us_per_step"] == first["serial_us_per_step"]
    # the measurement leaves the state as given: the same bits as the third scene, never timed
    for sim in sims:
        assert sim.steps == 0
        sim.step(60)
    for sim in sims[:2]:
        assert np.array_equal(sim.positions(), sims[2].positions())
        assert np.array_equal(sim.previous_positions(), sims[2].previous_positions())
