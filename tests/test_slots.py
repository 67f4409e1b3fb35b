"""Warm reuse of a closed simulation's fields and kernels (tcement/slots.py) when its contact
grid grew during its run: the next scene of the same shape takes the grown slot, compiles
nothing, and gives the bits of new fields."""

import numpy as np

import tcement as tc


def _clumped(seed=4, n=120, clump=24):
    """Masses in pairs in a 10 cm box, ``clump`` of them packed in one 18 mm grid cell: more than
    the cell capacity of 8, so the grid grows at its first build."""
    rng = np.random.default_rng(seed)
    b = tc.SceneBuilder(gravity=(0, 0, -9.81))
    x = rng.uniform(0, 0.1, (n, 3))
    x[:clump] = 0.05 + rng.uniform(0, 0.008, (clump, 3))
    b.add_masses(x, rng.uniform(0.005, 0.02, n), velocities=rng.normal(0, 0.3, (n, 3)), atom=np.arange(n) // 2)
    b.add_links(np.stack([np.arange(0, n, 2), np.arange(1, n, 2)], 1), tc.ViscoElastic(stiffness=100.0))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=500.0, threshold=0.018, damping=0.05), cell_capacity=8)
    return b


def test_a_slot_whose_grid_grew_serves_the_next_scene_of_its_shape_with_the_same_bits(compiled_kernels):
    from tcement import fieldtrees, slots

    slots.clear()
    fieldtrees.flush()  # what earlier tests freed: the queue starts empty
    compiled = compiled_kernels

    def run():
        sim = _clumped().finalize(dt=1e-4, precision="f64", execution="serial", check_stability=False)
        sim.step(150)
        out = (sim.positions(), sim.previous_positions(), sim.execution["kernels"], sim.stats()["grid_growths"],
               sim.solver.shape)
        sim.close()
        return out

    first = run()
    assert first[2] == "compiled" and first[3] >= 1  # new fields; the grid grew on the way
    assert first[4] != slots.shape_key(_clumped(), "f64", "shared", "serial", 9, False)  # it waits as grown
    before = len(compiled)
    again = run()
    # the grown slot: no kernel compiled (its state is reset by the copy kernels compiled with it); the
    # growth freed the first grid's fields, and freeing them (which clears every compiled kernel
    # in Taichi) waits in tcement.fieldtrees
    assert again[2] == "reused" and compiled[before:] == []
    assert again[3] == 0  # its grid was large enough from the start
    before = len(compiled)
    third = run()
    assert third[2] == "reused" and compiled[before:] == []
    for out in (again, third):
        assert np.array_equal(out[0], first[0]) and np.array_equal(out[1], first[1])
    slots.clear()


def test_a_reused_state_starts_as_a_new_one(compiled_kernels):
    """A closed simulation's state, reused by the next scene of its shape, holds what a new state
    holds (no break step -1, every other per-step field 0 but the positions) whatever its last
    run left in it, and clearing it compiles nothing."""
    from tcement import slots
    from tcement.model import State

    slots.clear()

    def snap(sim):
        s = sim.state.snapshot()
        return {k: s[k] for k in State.FIELDS}

    sim = _clumped().finalize(dt=1e-4, precision="f64", execution="serial", check_stability=False)
    new = snap(sim)
    assert np.all(new["link_break_step"] == -1)
    assert not any(np.any(new[k]) for k in State.FIELDS if k not in ("anchor", "offset", "disp", "link_break_step"))
    sim.step(50)
    for f in State.FIELDS[3:]:  # what a run leaves: breaks, damage, damped lengths
        getattr(sim.state, f).fill(3)
    sim.close()
    compiled_kernels.clear()
    sim = _clumped().finalize(dt=1e-4, precision="f64", execution="serial", check_stability=False)
    assert sim.execution["kernels"] == "reused" and compiled_kernels == []
    again = snap(sim)
    sim.close()
    slots.clear()
    for k in State.FIELDS:
        assert np.array_equal(again[k], new[k]), k


def test_freed_fields_wait_so_a_warm_slot_keeps_its_compiled_kernels(compiled_kernels):
    """Taichi clears every compiled kernel when any field tree is freed: a renderer closed, or
    another simulation's fields freed, between two cells must not make the next cell's reused
    slot compile its kernels again. Freed trees wait in a queue, freed together when it fills."""
    import taichi as ti

    from tcement import fieldtrees, slots

    slots.clear()
    fieldtrees.flush()

    def run():
        sim = _clumped().finalize(dt=1e-4, precision="f64", execution="serial", check_stability=False)
        sim.step(50)
        out = (sim.positions(), sim.execution["kernels"])
        sim.close()
        return out

    first = run()
    run()  # a second cell: the slot has served a refill before the tree below is freed
    fb = ti.FieldsBuilder()
    scratch = ti.field(ti.f32)
    fb.dense(ti.i, 16).place(scratch)
    tree = fb.finalize()
    scratch.fill(1.0)
    fieldtrees.release(tree, fieldtrees.nbytes_of(type("Owner", (), {})()))  # as a closed renderer does
    assert fieldtrees.pending() >= 1 and not tree.destroyed
    before = len(compiled_kernels)
    again = run()
    assert again[1] == "reused" and compiled_kernels[before:] == []
    assert np.array_equal(again[0], first[0])
    fieldtrees.flush()  # the queue freed at once: the kernels are compiled again, once
    assert tree.destroyed and fieldtrees.pending() == 0
    before = len(compiled_kernels)
    third = run()
    assert third[1] == "reused" and any(k.startswith("advance") for k in compiled_kernels[before:])
    assert np.array_equal(third[0], first[0])
    slots.clear()
