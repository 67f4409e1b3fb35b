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
    from tcement import slots

    slots.clear()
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
    # the grown slot: no step kernel compiled (only the small uploads of the grid rebuilt at its growth)
    assert again[2] == "reused" and not [k for k in compiled[before:] if k.startswith("advance")]
    assert again[3] == 0  # its grid was large enough from the start
    before = len(compiled)
    third = run()
    assert third[2] == "reused" and compiled[before:] == []
    for out in (again, third):
        assert np.array_equal(out[0], first[0]) and np.array_equal(out[1], first[1])
    slots.clear()
