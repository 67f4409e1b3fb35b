"""Room kept for links to come (``SceneBuilder.reserve_links``): a scene that settles before its
cement is set (the paper's walls) compiles its kernels once, steps the bits it stepped without
the room, and saves the state it saved without it."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import tcement as tc
from tcement import links as L
from tcement.builder import link_capacity
from tcement.config import parse_config

#: A wall of 2 x 2 lego bricks that settles 0.01 s before its cement sets (the paper's
#: construction stage, as configs/wall_lego.yaml has it), hit by a pendulum.
WALL = {
    "scene": {"walls": [{"atom": {"type": "lego", "mesh": 0.02, "mass": 0.01, "stiffness": 20000, "damping": 1.0,
                                  "prestress": 0.01},
                         "rows": 2, "per_row": 2, "position": [0.0, 0.0, 0.0099]}]},
    "cement": {"stiffness": 10000, "damping": 0.5, "peak_ratio": 1.02, "break_ratio": 1.06, "free_ratio": 1.09,
               "repulsion_stiffness": 200, "contact_distance": 0.021},
    "environment": {"medium_damping": 1.0e-4, "ground": {"stiffness": 2000, "damping": 30.0},
                    "friction": {"static": 0.9, "kinetic": 0.8},
                    "foundations": {"groups": ["wall0.row0"], "anchor": "bottom"},
                    "pendulum": {"pivot": [0.11, -0.04, 0.28], "length": 0.2, "bob_mass": 1.5, "bob_radius": 0.02,
                                 "angle": 45, "direction": "y"},
                    "collisions": {"stiffness": 10000, "damping": 0.5}},
    "simulation": {"dt": 1.25e-4, "duration": 0.3, "settle_time": 0.01, "settle_damping": 0.5, "execution": "serial",
                   "precision": "f32"},
}


def _wall():
    return parse_config(WALL, source="<wall>")


def _run(sim, steps=2400):
    sim.step(steps)
    return sim.get_state(), sim.positions(), sim.previous_positions(), sim.link_states()


def test_a_wall_that_settles_compiles_its_step_kernel_once(compiled_kernels):
    """The settle stage runs on fields with room for the cement, so setting the cement takes
    the same fields and kernels: the step kernel is compiled once, not once per stage."""
    from tcement import slots

    slots.clear()
    sim = tc.build_scene(_wall())
    assert sim.scene.cement_links > 0
    assert sim.execution["kernels"] == "reused"  # the cemented scene took the settle stage's fields
    assert compiled_kernels.count("advance_serial") == 1
    assert compiled_kernels.count("upload") <= 3  # the model's, the supports' and the grid's, once each
    assert sim.model.nl <= sim.model.link_capacity
    sim.close()


def test_the_room_changes_no_bit_of_the_run_nor_of_its_saved_state(monkeypatch):
    """The same wall with and without the room: the same positions, link states and saved state
    (get_state leaves the empty rows out: a checkpoint is the same either way), and a state set
    back on the roomy fields continues bit for bit."""
    from tcement import slots

    slots.clear()
    roomy = tc.build_scene(_wall())
    assert roomy.model.link_capacity > roomy.model.nl  # the room is there, partly empty
    with_room = _run(roomy)
    monkeypatch.setattr(tc.SceneBuilder, "reserve_links", lambda self, count, params: None)
    slots.clear()
    plain = tc.build_scene(_wall())
    assert plain.model.link_capacity == plain.model.nl
    without = _run(plain)
    assert with_room[0].keys() == without[0].keys()
    for k in without[0]:
        assert with_room[0][k].shape == without[0][k].shape, k
        assert np.array_equal(with_room[0][k], without[0][k]), k
    for a, b in zip(with_room[1:], without[1:]):
        assert np.array_equal(a, b)
    assert np.count_nonzero(with_room[3]) > 0  # the pendulum broke cement: the latches are compared
    saved = roomy.get_state()
    ahead = _run(roomy, 200)[1]
    roomy.set_state(saved)
    assert np.array_equal(_run(roomy, 200)[1], ahead)
    roomy.close()
    plain.close()


def _lattice(reserve, internal_links=True):
    """64 masses on a 1 cm lattice, 8 atoms of 8 (with internal links or none), settling 50 steps
    with room for ``reserve`` links (None: no room), then cemented (damped cement) and run 100
    steps. Returns the simulation and the room left after the cement (< 0: it did not fit)."""
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81))
    x = np.stack(np.meshgrid(*(np.arange(4) * 0.01,) * 3, indexing="ij"), -1).reshape(-1, 3)
    b.add_masses(x, 0.01, atom=np.arange(len(x)) // 8)
    ids = np.arange(len(x))
    if internal_links:
        b.add_links(np.stack([ids[0::2], ids[1::2]], 1), tc.ViscoElastic(stiffness=500.0, damping=0.1))
    cement = tc.Cement(stiffness=300.0, damping=0.05)
    if reserve is not None:
        b.reserve_links(reserve, cement)
    sim = b.finalize(dt=1e-4, precision="f64", execution="serial")
    rows = sim.model.link_capacity
    sim.step(50)
    new = sim.cement(cement, contact_distance=0.0101)
    sim.step(100)
    return sim, rows - sim.model.nl


@pytest.mark.parametrize("reserve, internal_links, fits", [(0, True, False), (100, False, True), (100, True, True)],
                         ids=["too-small", "no-links-before", "room-enough"])
def test_cement_set_in_the_room_or_beyond_it_steps_the_bits_of_a_scene_without_room(reserve, internal_links, fits):
    """Whether the cement fits the room (the same fields, nothing compiled) or not (new fields),
    and whether the scene had links before it or none (its damped lengths start with the
    cement), the run is the one without room, bit for bit."""
    from tcement import slots

    slots.clear()
    sim, room_left = _lattice(reserve, internal_links)
    assert (room_left >= 0) == fits
    assert sim.execution["kernels"] == ("reused" if fits else "compiled")
    slots.clear()
    plain, _ = _lattice(None, internal_links)
    assert plain.model.link_capacity == plain.model.nl
    assert np.array_equal(sim.positions(), plain.positions())
    assert np.array_equal(sim.previous_positions(), plain.previous_positions())
    assert np.array_equal(sim.link_states(), plain.link_states())
    sim.close()
    plain.close()


def test_reserve_links_refuses_bad_input():
    b = tc.SceneBuilder()
    with pytest.raises(ValueError, match="count must be >= 0"):
        b.reserve_links(-1, tc.Cement(stiffness=1.0))
    with pytest.raises(ValueError, match="link type"):
        b.reserve_links(10, "cement")
    with pytest.raises(ValueError, match="whole number"):
        b.reserve_links("many", tc.Cement(stiffness=1.0))
    with pytest.raises(ValueError, match="whole number"):
        b.reserve_links(2.7, tc.Cement(stiffness=1.0))
    with pytest.raises(ValueError, match="link type"):
        b.reserve_links(10, [])


def test_a_reserve_for_several_cements_compiles_in_what_any_of_them_needs():
    """The cement of regions (a config's cement.regions, cement.ceiling) may be damped or tire
    where the main cement does not: the reserve takes every one, so the cemented scene has the
    settle stage's shape."""
    b = tc.SceneBuilder()
    plain = tc.Cement(stiffness=1.0)
    tiring = tc.Cement(stiffness=1.0, damping=0.1, fatigue=tc.Fatigue(exponent=4.0, endurance=0.3))
    alone = b.reserve_links(10, plain)
    assert not alone.damped and not alone.fatigue
    both = b.reserve_links(10, [plain, tiring])
    assert both.damped and both.fatigue and both.types == (L.CEMENT,) and both.capacity == alone.capacity


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2_000_000), st.integers(0, 50))
def test_link_capacity_holds_the_links_with_a_little_room_and_groups_nearby_counts(links, more):
    cap = link_capacity(links)
    assert cap >= max(links, 1)
    assert cap - links <= max(64, links / 16)  # at most a sixteenth (or 64 rows) more
    assert link_capacity(links + more) >= cap  # never smaller for more links
    assert link_capacity(cap) == cap  # a capacity is its own


def _spreading(keep_box: bool, monkeypatch):
    """8 atoms of 8 masses (1 cm lattice) flying apart at 0.6 m/s with contacts, room for cement,
    cemented after 100 steps (6 mm of spread each way: the scene's box, and so a new contact
    grid's shape, has changed), then 200 steps more."""
    from tcement import slots
    from tcement.environment.contacts import ContactGrid

    if not keep_box:
        monkeypatch.setattr(ContactGrid, "_kept_box", staticmethod(lambda builder, pos, cell: None))
    slots.clear()
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    x = np.stack(np.meshgrid(*(np.arange(4) * 0.01,) * 3, indexing="ij"), -1).reshape(-1, 3)
    atom = np.arange(len(x)) // 8
    v = np.zeros_like(x)
    v[:, 0] = np.where(x[:, 0] < 0.015, -0.6, 0.6)
    b.add_masses(x, 0.01, velocities=v, atom=atom)
    ids = np.arange(len(x))
    b.add_links(np.stack([ids[0::2], ids[1::2]], 1), tc.ViscoElastic(stiffness=500.0, damping=0.1))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=500.0, threshold=0.008, damping=0.05))
    cement = tc.Cement(stiffness=300.0, damping=0.05)
    b.reserve_links(100, cement)
    sim = b.finalize(dt=1e-4, precision="f64", execution="serial")
    box = sim.solver.contacts.dims.copy()
    sim.step(100)
    sim.cement(cement, contact_distance=0.0101)
    fresh = ContactGrid.geometry(_without_box(sim.builder))["dims"]
    sim.step(200)
    out = (sim.execution["kernels"], box, np.array(sim.solver.contacts.dims), fresh, sim.positions(),
           sim.link_states())
    sim.close()
    return out


def _without_box(builder):
    c = builder.copy()
    c.contact_grid_box = None
    return c


def test_a_scene_that_spreads_before_its_cement_keeps_its_contact_grid_and_its_kernels(monkeypatch):
    """The scene rebuilt by Simulation.cement keeps the running grid's box while every mass is
    well inside it (a new box would change the grid's shape, and so compile again); the grid
    decides only which lists hold a pair, so the run is the same bit for bit either way."""
    kept = _spreading(True, monkeypatch)
    assert not np.array_equal(kept[3], kept[1])  # a box made anew would have another shape
    assert np.array_equal(kept[2], kept[1]) and kept[0] == "reused"
    other = _spreading(False, monkeypatch)
    assert other[0] == "compiled" and np.array_equal(other[2], other[3])
    assert np.array_equal(kept[4], other[4]) and np.array_equal(kept[5], other[5])
