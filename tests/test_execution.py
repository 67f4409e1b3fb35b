"""The execution choice (tcement.execution): measured at ``finalize`` when neither ``threads`` nor
``execution`` decides it, and kept in-process by scene shape, which includes the steps per launch;
a blow-up stops every execution after the same step."""

import numpy as np
import pytest

import tcement as tc
from tcement import execution


def test_a_finalize_with_other_steps_per_launch_measures_the_choice_afresh(monkeypatch, tmp_path):
    """The cost of a step depends on ``steps_per_launch`` (steps fused in one launch), so a second
    finalize of the same scene with another ``steps_per_launch`` times the kernels again; one with
    the first again reuses the first choice without timing anything. Timing leaves the state
    as it was given: stepping then gives the bits of the scene that was not timed."""
    monkeypatch.setattr(execution, "_CHOICES", {})  # nothing measured earlier in this process counts
    monkeypatch.setenv("TCEMENT_CACHE_DIR", str(tmp_path))  # nor on this machine
    timed = []
    orig = execution._time_per_step

    def spy(solver, state, snap, unit):
        timed.append((solver.execution, unit))
        return orig(solver, state, snap, unit)

    monkeypatch.setattr(execution, "_time_per_step", spy)
    b = tc.SceneBuilder()
    b.add_atom(tc.atoms.cube(mesh=0.02), position=(0.0, 0.0, 0.011))
    sims, counts = [], []
    for spl in (3, 5, 3):
        sims.append(b.finalize(dt=1e-4, steps_per_launch=spl))
        counts.append(len(timed))
    first, second, third = (s.execution for s in sims)
    assert counts[0] >= 1 and ("serial", 3) in timed[:counts[0]], timed
    assert counts[1] > counts[0] and ("serial", 5) in timed[counts[0]:counts[1]], timed
    assert "earlier in this process" not in second["reason"] and "serial_us_per_step" in second, second
    assert counts[2] == counts[1], timed  # the same shape and steps per launch: the first measurement
    assert third["mode"] == first["mode"] and "earlier in this process" in third["reason"], third
    assert third["serial_us_per_step"] == first["serial_us_per_step"]
    # the measurement leaves the state as given: the same bits as the third scene, never timed
    for sim in sims:
        assert sim.steps == 0
        sim.step(60)
    for sim in sims[:2]:
        assert np.array_equal(sim.positions(), sims[2].positions())
        assert np.array_equal(sim.previous_positions(), sims[2].previous_positions())


def test_a_measured_choice_is_kept_on_disk_and_a_later_process_compiles_only_its_kernel(monkeypatch, tmp_path):
    """The choice measured at one finalize is stored in the user cache (by machine and scene shape);
    a later process (its in-process memory empty) builds only the stored mode's solver and times
    nothing; a change of the kernels' code measures again."""
    from tcement import solver as S
    from tcement import usercache

    monkeypatch.setenv("TCEMENT_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(execution, "_CHOICES", {})
    monkeypatch.setattr(execution, "CLOSE", 0.0)  # no close call measured again (tested below)
    timed, built = [], []
    orig_time, orig_init = execution._time_per_step, S.Solver.__init__

    def spy_time(solver, state, snap, unit):
        timed.append(solver.execution)
        return orig_time(solver, state, snap, unit)

    def spy_init(self, *a, **kw):
        built.append(kw.get("execution"))
        orig_init(self, *a, **kw)

    monkeypatch.setattr(execution, "_time_per_step", spy_time)
    monkeypatch.setattr(S.Solver, "__init__", spy_init)
    b = tc.SceneBuilder()
    b.add_atom(tc.atoms.cube(mesh=0.02), position=(0.0, 0.0, 0.011))
    first = b.finalize(dt=1e-4, steps_per_launch=3)
    assert timed and first.execution["mode"] in ("serial", "parallel")
    stored = usercache.load(execution.KIND)
    assert len(stored) == 1 and next(iter(stored.values()))["mode"] == first.execution["mode"]
    monkeypatch.setattr(execution, "_CHOICES", {})  # a new process: nothing in memory
    timed.clear()
    built.clear()
    second = b.finalize(dt=1e-4, steps_per_launch=3)
    assert timed == [] and built == [first.execution["mode"]]
    assert second.execution["mode"] == first.execution["mode"]
    assert "measured on this machine before" in second.execution["reason"]
    assert second.execution["serial_us_per_step"] == first.execution["serial_us_per_step"]
    monkeypatch.setattr(execution, "_CHOICES", {})
    monkeypatch.setattr(execution, "_SOURCES", ["other kernels"])
    b.finalize(dt=1e-4, steps_per_launch=3)
    assert timed and len(usercache.load(execution.KIND)) == 2


def _scripted_races(monkeypatch, tmp_path, times):
    """Finalize the same small scene in one new process after another (nothing in memory, one
    cache folder), the races between serial and parallel returning ``times`` in turn (seconds per
    step); the execution info of each, and how many races each ran."""
    monkeypatch.setenv("TCEMENT_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(execution, "dispatch_cost", lambda: 0.0)  # a parallel step could always win
    monkeypatch.setattr(execution, "runtime_threads", lambda: 2)
    script = iter(times)
    raced = []
    monkeypatch.setattr(execution, "_race", lambda a, b, state, snap, unit: raced.append(1) or next(script))
    b = tc.SceneBuilder()
    b.add_atom(tc.atoms.cube(mesh=0.02), position=(0.0, 0.0, 0.011))
    infos, races = [], []
    for _ in range(len(times) + 1):
        monkeypatch.setattr(execution, "_CHOICES", {})  # a new process
        before = len(raced)
        sim = b.finalize(dt=1e-4, steps_per_launch=3)
        infos.append(sim.execution)
        races.append(len(raced) - before)
        sim.close()
    return infos, races


def test_a_close_call_is_measured_again_and_the_best_times_decide(monkeypatch, tmp_path):
    """Serial won by 5 %: the next process measures again; with parallel at its best 10 % under
    serial's best of both measurements, parallel is chosen and no later process measures."""
    infos, races = _scripted_races(monkeypatch, tmp_path, [(100e-6, 105e-6), (120e-6, 90e-6)])
    assert races == [1, 1, 0]
    assert infos[0]["mode"] == "serial" and infos[0]["measurements"] == 1
    assert infos[1]["mode"] == "parallel" and infos[1]["measurements"] == 2
    assert (infos[1]["serial_us_per_step"], infos[1]["parallel_us_per_step"]) == (100.0, 90.0)
    assert "best of 2 measurements" in infos[1]["reason"]
    assert infos[2]["mode"] == "parallel" and "measured on this machine before" in infos[2]["reason"]


def test_a_close_call_is_measured_at_most_three_times(monkeypatch, tmp_path):
    """Three close races; the fourth process takes the best of the three for each mode."""
    infos, races = _scripted_races(monkeypatch, tmp_path, [(100e-6, 101e-6), (99e-6, 102e-6), (101e-6, 103e-6)])
    assert races == [1, 1, 1, 0]
    assert [i["mode"] for i in infos] == ["serial"] * 4 and infos[2]["measurements"] == 3
    assert (infos[3]["serial_us_per_step"], infos[3]["parallel_us_per_step"]) == (99.0, 101.0)


def test_a_blow_up_stops_every_execution_after_the_same_step():
    """Serial launches break out of their step loop at a blow-up; parallel launches must skip
    the steps after it too, so the step count and the state reported agree."""
    ends = []
    for mode, spl in (("serial", 9), ("parallel", 9), ("parallel", 1)):
        b = tc.SceneBuilder(gravity=(0, 0, 0))
        a = b.add_mass((0, 0, 0), mass=0.001)
        c = b.add_mass((0.1, 0, 0), mass=0.001)
        b.add_link(a, c, tc.ViscoElastic(stiffness=1e9), rest_length=0.05)  # far over the bound
        sim = b.finalize(dt=1e-3, check_stability=False, steps_per_launch=spl, execution=mode)
        with pytest.raises(tc.SimulationBlowUp, match="at step 1 "):
            sim.step(100)
        ends.append((sim.steps, sim.positions()))
        sim.close()
    assert [e[0] for e in ends] == [2, 2, 2]
    assert all(np.array_equal(e[1], ends[0][1], equal_nan=True) for e in ends)


def test_the_stored_choice_is_keyed_by_every_module_of_the_step_kernels():
    """A change to any module that writes Taichi kernels or funcs of a step (or the link-type
    table they are made from) measures the choice again: each is in the code hash. Only the
    dispatch probe (execution.py) and the front-end helpers (taichi_frontend.py) stay out."""
    from pathlib import Path

    root = Path(execution.__file__).resolve().parent
    hashed = {p.resolve() for p in execution.code_paths()}
    makes_kernels = {p.resolve() for p in root.rglob("*.py")
                     if "@ti.kernel" in p.read_text() or "@ti.func" in p.read_text()}
    outside = {root / "execution.py", root / "taichi_frontend.py"}
    assert makes_kernels - outside - hashed == set()
    assert root / "links.py" in hashed  # the table the force funcs are chosen from


def test_a_stored_choice_with_a_bad_measurement_count_is_measured_again(monkeypatch, tmp_path):
    """A cache entry whose count is not a positive integer (a hand-edited or damaged file) is
    ignored, not a traceback inside finalize."""
    from tcement import usercache

    monkeypatch.setenv("TCEMENT_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(execution, "_CHOICES", {})
    b = tc.SceneBuilder()
    b.add_atom(tc.atoms.cube(mesh=0.02), position=(0.0, 0.0, 0.011))
    first = b.finalize(dt=1e-4, steps_per_launch=3)
    (disk, entry), = usercache.load(execution.KIND).items()
    for bad in ("two", 0, 2.5, None):
        usercache.put(execution.KIND, disk, dict(entry, serial_us_per_step=100.0, parallel_us_per_step=104.0,
                                                 measurements=bad))
        monkeypatch.setattr(execution, "_CHOICES", {})
        again = b.finalize(dt=1e-4, steps_per_launch=3)
        assert "measured on this machine before" not in again.execution["reason"], bad
        assert again.execution["mode"] in ("serial", "parallel")
    first.close()
