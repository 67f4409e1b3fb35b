"""What a run costs besides its physics: the offline cache stays usable after a killed
process, summary.json splits the wall time, and the per-frame measures give the same numbers
as a direct computation."""

import os
import time

from tcement import runtime


def test_a_stale_offline_cache_lock_is_removed_and_a_fresh_one_kept(tmp_path):
    lock = tmp_path / "ticache.lock"
    lock.write_bytes(b"")
    assert not runtime.clear_stale_cache_lock(str(tmp_path))  # held now by a live reader
    assert lock.exists()
    old = time.time() - runtime.STALE_CACHE_LOCK_S - 5
    os.utime(lock, (old, old))  # left by a process killed while it held the lock
    assert runtime.clear_stale_cache_lock(str(tmp_path))
    assert not lock.exists()
    assert not runtime.clear_stale_cache_lock(str(tmp_path))  # nothing to remove


DROP = """scene:
  blocks:
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.0, 0.0, 0.05]
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.04, 0.0, 0.05]
cement: {stiffness: 500, contact_distance: 0.021}
simulation: {dt: 2.0e-4, duration: 0.08, threads: 1}
output: {fps: 50}
"""


def test_summary_splits_the_wall_time(tmp_path):
    import yaml

    from tcement.config import parse_config
    from tcement.run import run
    from tcement.timings import PHASES

    cfg = parse_config(yaml.safe_load(DROP), source="<drop>")
    s = run(cfg, out_dir=tmp_path / "run", render=False, progress=False, log=lambda m: None, checkpoint_every=0)
    t = s["timings"]
    assert set(t) == {f"{p}_s" for p in PHASES} | {"other_s"}
    for name in ("scene", "compile", "stepping", "measures", "outputs", "plots"):
        assert t[f"{name}_s"] > 0, name
    assert t["render_s"] == t["encode_s"] == t["settle_s"] == 0.0  # no rendering, no settling
    inner = sum(v for k, v in t.items() if k not in ("startup_s", "other_s"))
    assert abs(inner + t["other_s"] - s["wall_time_s"]) < 1e-3
    assert t["stepping_s"] <= s["sim_wall_s"]  # the frame loop holds the stepping


def _naive(sim, tracker):
    """The per-atom series of one frame computed directly, atom by atom."""
    import numpy as np

    x, v = sim.positions(), sim.velocities()
    frags = sim.fragments()
    att = set(sim.attached_to_supports())
    atoms = [int(a) for a in tracker.atoms]
    atom_of = sim.model.np["atom"]
    label = [next((k for k, g in enumerate(frags) if a in g), -1) for a in atoms]
    speed = [float(np.linalg.norm(v[atom_of == a], axis=1).max()) for a in atoms]
    on = x[:, 2] - tracker.ground_h < tracker.ground_r + tracker.ground_tol
    own = [bool(on[atom_of == a].any()) for a in atoms]
    grounded = [any(own[m] for m in range(len(atoms)) if label[m] == label[k]) for k in range(len(atoms))]
    return label, speed, own, grounded, [a in att for a in atoms], len(frags)


def test_the_frame_measures_follow_breaks_and_match_a_direct_computation(monkeypatch):
    import numpy as np
    import yaml

    from tcement.config import parse_config
    from tcement.run import Tracker
    from tcement.scenes import build_scene

    sim = build_scene(parse_config(yaml.safe_load(DROP), source="<drop>"))
    tracker = Tracker(sim)
    calls = []
    real = type(sim).fragments
    monkeypatch.setattr(type(sim), "fragments", lambda self: calls.append(1) or real(self))
    for frame in range(3):
        row = tracker.measure(frame)
        sim.step(40)
    assert len(calls) == 1 and row["fragments"] == 1  # nothing broke: the fragments were found once
    # pull the second cube away: its cement breaks, and the next frame sees two fragments
    x = sim.positions()
    second = sim.model.np["atom"] == int(tracker.atoms[1])
    x[second, 0] += 0.01
    sim.set_positions(x, keep_velocities=False)
    sim.step(1)
    assert sim.broken_links() > 0
    row = tracker.measure(3)
    assert len(calls) == 2 and row["fragments"] == 2
    label, speed, own, grounded, attached, nfrag = _naive(sim, tracker)
    assert tracker.labels[-1].tolist() == label and nfrag == row["fragments"]
    assert np.array_equal(tracker.speed[-1], speed)  # bit for bit: a max is exact
    assert tracker.own_grounded[-1].tolist() == own and tracker.grounded[-1].tolist() == grounded
    assert tracker.attached[-1].tolist() == attached
    sim.close()


def test_the_cheaper_taichi_front_end_decides_and_reports_as_taichi_does():
    import pytest
    import taichi as ti
    from taichi.lang import kernel_impl

    from tcement import taichi_frontend

    runtime.ensure("cpu")
    assert taichi_frontend.install() and kernel_impl._inside_class is taichi_frontend._inside_class
    original = taichi_frontend.ORIGINAL["inside_class"]
    seen = []

    def both(level_of_class_stackframe):  # called where Taichi calls it; one frame deeper for each
        seen.append((original(level_of_class_stackframe + 1),
                     taichi_frontend._inside_class(level_of_class_stackframe + 1)))
        return seen[-1][1]

    kernel_impl._inside_class = both
    try:
        @ti.data_oriented
        class Holder:
            def __init__(self):
                self.x = ti.field(ti.f32, shape=4)

            @ti.kernel
            def fill(self, v: ti.f32):
                for i in self.x:
                    self.x[i] = v + self.twice(i)

            @ti.func
            def twice(self, i):
                return 2.0 * i

        @ti.kernel
        def plain(a: ti.f32) -> ti.f32:
            return a + 1.0
    finally:
        kernel_impl._inside_class = taichi_frontend._inside_class
    assert seen == [(True, True), (True, True), (False, False)]
    h = Holder()
    h.fill(1.0)
    assert h.x.to_numpy().tolist() == [1.0, 3.0, 5.0, 7.0] and plain(1.0) == 2.0

    @ti.kernel
    def broken(a: ti.f32) -> ti.f32:
        return a + no_such_name  # noqa: F821

    with pytest.raises(Exception) as err:
        broken(1.0)
    text = str(err.value)
    assert "test_startup.py" in text and "no_such_name" in text and "^^^^" in text


def test_taichi_keeps_its_kernels_in_tcements_cache_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("TCEMENT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("TI_OFFLINE_CACHE_FILE_PATH", raising=False)
    monkeypatch.delenv("TCEMENT_TAICHI_CACHE_DIR", raising=False)  # (the tests' own setting)
    assert runtime.offline_cache_dir() == str(tmp_path / "taichi-1.7.4")
    monkeypatch.setenv("TI_OFFLINE_CACHE_FILE_PATH", "/somewhere/else")
    assert runtime.offline_cache_dir() is None  # the user's choice is Taichi's to apply


def test_the_user_cache_keeps_entries_per_machine_and_survives_a_bad_file(tmp_path, monkeypatch):
    from tcement import usercache

    monkeypatch.setenv("TCEMENT_CACHE_DIR", str(tmp_path))
    assert usercache.get("execution", "a") is None
    assert usercache.put("execution", "a", {"mode": "serial"}) and usercache.put("execution", "b", 2)
    assert usercache.get("execution", "a") == {"mode": "serial"} and usercache.get("execution", "b") == 2
    files = list(tmp_path.glob("execution-*.json"))
    assert len(files) == 1 and usercache.machine_key() in files[0].name
    monkeypatch.setattr(usercache, "machine_key", lambda: "another-machine")
    assert usercache.get("execution", "a") is None  # another machine's timings are not used here
    files[0].write_text("{not json")
    monkeypatch.undo()
    monkeypatch.setenv("TCEMENT_CACHE_DIR", str(tmp_path))
    assert usercache.load("execution") == {} and usercache.put("execution", "c", 3)
    assert usercache.get("execution", "c") == 3


def test_a_second_finalize_of_the_same_shape_compiles_nothing_and_gives_the_same_bits(compiled_kernels):
    """A closed simulation's fields and kernels serve the next scene of the same shape (another
    cement, the same masses and links): its finalize and steps compile no kernel at all, and it
    gives bit for bit the state of a scene built on new fields."""
    import numpy as np
    import yaml

    from tcement import slots
    from tcement.config import parse_config
    from tcement.scenes import build_scene

    compiled = compiled_kernels

    def cfg(stiffness):
        c = yaml.safe_load(DROP)
        c["cement"]["stiffness"] = stiffness
        c["environment"] = {"collisions": {"stiffness": 5000, "damping": 0.2}}
        return parse_config(c, source="<drop>")

    def run(stiffness):
        sim = build_scene(cfg(stiffness))
        sim.step(300)
        x = sim.positions()
        x[sim.model.np["atom"] == 1, 0] += 0.004  # pull the second cube: some cement breaks
        sim.set_positions(x)
        sim.step(200)
        out = (sim.get_state(), sim.break_log(), sim.execution)
        sim.close()
        return out

    first_state, first_breaks, first_exec = run(500.0)
    assert first_breaks and first_exec["kernels"] in ("compiled", "reused")
    _, other_breaks, other_exec = run(80.0)  # other values, the same shape: its slot is first's
    assert other_exec["kernels"] == "reused" and other_breaks != first_breaks
    before = len(compiled)
    again_state, again_breaks, again_exec = run(500.0)
    assert again_exec["kernels"] == "reused" and compiled[before:] == []
    assert again_breaks == first_breaks
    assert set(again_state) == set(first_state)
    for k, v in first_state.items():
        assert np.array_equal(np.asarray(again_state[k]), np.asarray(v)), k
    assert slots.waiting() >= 1
