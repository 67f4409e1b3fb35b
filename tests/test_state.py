"""tcement/model.py State: every per-step field declared in ``State.FIELDS`` survives a
snapshot, a checkpoint file and a restore (a field left out of any of them is a silent bug)."""

import numpy as np
import pytest

import tcement as tc
from tcement.model import State
from tcement.run.outputs import CHECKPOINT_VERSION, load_checkpoint, save_checkpoint_files


def _pulled_apart_pair(precision="f64"):
    """Two dumbbell atoms (damped links) cemented end to end and flying apart: by the end of
    ``_run`` the cement has broken; and two single masses cemented to each other, swinging
    gently on their joint: its cement (which tires) has been through a cycle of load by then.
    So every declared field holds values of its own."""
    b = tc.SceneBuilder()
    a0 = b.add_masses([[0.0, 0, 0], [0.1, 0, 0]], 1.0, velocities=[[-0.6, 0, 0]] * 2, atom=0)
    a1 = b.add_masses([[0.2, 0, 0], [0.3, 0, 0]], 1.0, velocities=[[0.6, 0, 0]] * 2, atom=1)
    b.add_masses([[0.0, 1.0, 0]], 1.0, velocities=[[-0.01, 0, 0]], atom=2)
    b.add_masses([[0.1, 1.0, 0]], 1.0, velocities=[[0.01, 0, 0]], atom=3)
    b.add_link(a0[0], a0[1], tc.ViscoElastic(stiffness=1e4, damping=1.0))
    b.add_link(a1[0], a1[1], tc.ViscoElastic(stiffness=1e4, damping=1.0))
    b.cement(tc.Cement(stiffness=1e3, damping=0.1, fatigue=tc.Fatigue(exponent=1.0, endurance=0.0)),
             contact_distance=0.11)
    return b.finalize(dt=1e-4, precision=precision, threads=1)


def _run(sim):
    sim.step(400)
    x = sim.positions()
    sim.set_positions(x + np.array([0.0, 0.0, 0.5]))  # moves the shared anchor too
    sim.step(37)


def test_a_checkpoint_round_trip_restores_every_declared_state_field(tmp_path):
    src = _pulled_apart_pair()
    _run(src)
    assert src.broken_links() == 1
    snap = src.get_state()
    assert set(State.FIELDS) <= set(snap), "a declared field is missing from the snapshot"
    save_checkpoint_files(tmp_path, {"version": CHECKPOINT_VERSION}, snap, {})
    _, loaded, _ = load_checkpoint(tmp_path)

    dst = _pulled_apart_pair()
    for name in State.FIELDS:  # a restore that skipped a field would leave it different
        assert not np.array_equal(getattr(dst.state, name).to_numpy(), snap[name]), name
    dst.set_state(loaded)
    for name in State.FIELDS:
        np.testing.assert_array_equal(getattr(dst.state, name).to_numpy(), snap[name], err_msg=name)
    src.step(300)
    dst.step(300)
    np.testing.assert_array_equal(dst.positions(), src.positions())
    src.close()
    dst.close()


def test_a_snapshot_without_a_declared_field_is_refused():
    sim = _pulled_apart_pair()
    full = sim.get_state()
    for name in State.FIELDS:  # refused before anything is written: the same sim serves every field
        snap = dict(full)
        del snap[name]
        with pytest.raises(ValueError, match=name):
            sim.set_state(snap)
    sim.close()


#: Taichi's own copy kernels, compiled once for every field they fill or read (to_numpy, from_numpy, fill)
_PER_FIELD_COPIES = {"ext_arr_to_matrix", "matrix_to_ext_arr", "ext_arr_to_tensor", "tensor_to_ext_arr", "fill_field"}


def test_reading_and_writing_the_state_compiles_no_copy_kernel_per_field(compiled_kernels):
    """A frame's measures, a snapshot, a restore and positions set from the host go through the
    state's two copy kernels (tcement/device_io.py), not one Taichi copy kernel per field."""
    b = tc.SceneBuilder()  # a shape of its own: no closed simulation's fields (and kernels) to reuse
    a = b.add_masses([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]], 1.0, atom=0)
    b.add_masses([[0.31, 0, 0]], 1.0, atom=1)
    b.add_link(a[0], a[1], tc.ViscoElastic(stiffness=1e4, damping=1.0))
    b.add_link(a[1], a[2], tc.ViscoElastic(stiffness=1e4, damping=1.0))
    b.cement(tc.Cement(stiffness=1e3, damping=0.1, fatigue=tc.Fatigue(exponent=1.0, endurance=0.0)),
             contact_distance=0.12)
    sim = b.finalize(dt=1e-4, precision="f32", threads=1)
    compiled_kernels.clear()  # (the solver's constants are written at finalize with one from_numpy)
    sim.step(10)
    sim.positions(), sim.velocities(), sim.link_states(), sim.damages(), sim.break_log(), sim.energy()
    snap = sim.get_state()
    sim.set_positions(sim.positions() + 0.01)
    sim.set_state(snap)
    sim.step(10)
    sim.positions()
    per_field = sorted(set(compiled_kernels) & _PER_FIELD_COPIES)
    assert not per_field, f"per-field copy kernels compiled: {per_field} (all compiled: {compiled_kernels})"
    sim.close()


def test_each_part_of_the_state_copies_its_own_fields_and_leaves_the_others():
    """The state kernels' parts (positions, links, damped lengths, fatigue) against numpy: random
    values written to one part come back exactly, and every other field keeps its values."""
    from tcement.device_io import PARTS, fields_of

    sim = _pulled_apart_pair("f32")
    _run(sim)
    st = sim.state
    base = st.snapshot()
    rng = np.random.default_rng(7)
    for bit in PARTS:
        arrays = {}
        for name in fields_of(bit):
            ref = base[name]
            arrays[name] = (rng.integers(-5, 5, ref.shape) if ref.dtype.kind == "i" else
                            rng.normal(size=ref.shape)).astype(ref.dtype)
        st._upload(arrays, bit)
        got = st.snapshot()
        for name in State.FIELDS:
            np.testing.assert_array_equal(got[name], arrays[name] if name in arrays else base[name],
                                          err_msg=f"part {bit}: {name}")
        st.restore(base)
    sim.close()
