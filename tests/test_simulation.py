"""tcement/simulation.py Simulation: the fingerprint (every declared fact the dynamics depend on,
the link table's dynamic columns, the model's scene and drive arrays and the scene's constants,
changes it, and what is declared not to matter does not, so a snapshot of one scene is never
taken for another); ``attached_to_supports`` follows the intact cement from a fixed atom;
``set_positions`` keeps or zeroes the velocities."""

import numpy as np
import pytest

import tcement as tc
from tcement.builder import LinkTable
from tcement.model import Model


@pytest.fixture(scope="module")
def sim():
    """A driven mass, damped visco-elastic links and tiring cement: every kind of column holds
    values of its own."""
    b = tc.SceneBuilder(medium_damping=0.01)
    a0 = b.add_masses([[0.0, 0, 0], [0.1, 0, 0]], 1.0, atom=0)
    a1 = b.add_masses([[0.2, 0, 0], [0.3, 0, 0]], 1.0, atom=1)
    b.add_link(a0[0], a0[1], tc.ViscoElastic(stiffness=1e4, damping=1.0))
    b.add_link(a1[0], a1[1], tc.ViscoElastic(stiffness=1e4, damping=1.0))
    b.cement(tc.Cement(stiffness=1e3, damping=0.1, fatigue=tc.Fatigue(exponent=1.0, endurance=0.1)),
             contact_distance=0.11)
    b.drive([a0[0]], tc.Sinusoid(amplitude=(0.0, 0.0, 0.01), frequency=2.0))
    s = b.finalize(dt=1e-4, precision="f64", threads=1, execution="serial")
    yield s
    s.close()


def _changed(value):
    """``value`` with its first element changed (a number: plus one)."""
    if np.ndim(value) == 0:
        return value + 1.0
    a = np.array(value, copy=True)
    flat = a.reshape(-1)
    flat[0] = ~flat[0] if a.dtype == bool else flat[0] + 1
    return a


def _fingerprint_with(sim, owner, name, value):
    """The fingerprint while ``owner``'s ``name`` (an attribute, or a key of a dict) is ``value``."""
    get = owner.__getitem__ if isinstance(owner, dict) else lambda k: getattr(owner, k)
    put = owner.__setitem__ if isinstance(owner, dict) else lambda k, v: setattr(owner, k, v)
    old = get(name)
    put(name, value)
    try:
        return sim.fingerprint()
    finally:
        put(name, old)


def test_every_dynamic_link_column_is_in_the_fingerprint(sim):
    base = sim.fingerprint()
    t = sim.model.links
    assert t.count == 3 and set(np.unique(t.type)) == {tc.links.VISCO_ELASTIC, tc.links.CEMENT}
    columns = LinkTable.dynamic_columns()
    assert set(columns) == set(LinkTable.__dataclass_fields__) - set(LinkTable.NOT_IN_DYNAMICS)
    missed = [c for c in columns if _fingerprint_with(sim, t, c, _changed(getattr(t, c))) == base]
    assert missed == [], f"link columns left out of the fingerprint: {missed}"
    assert sim.fingerprint() == base


def test_columns_declared_outside_the_dynamics_leave_the_fingerprint_alone(sim):
    base = sim.fingerprint()
    t = sim.model.links
    assert LinkTable.NOT_IN_DYNAMICS
    for c in LinkTable.NOT_IN_DYNAMICS:
        assert _fingerprint_with(sim, t, c, _changed(getattr(t, c))) == base, c


def test_every_declared_model_array_and_constant_is_in_the_fingerprint(sim):
    base = sim.fingerprint()
    m = sim.model
    assert set(m.np) == set(Model.NP_ARRAYS)
    hashed = [k for k, role in Model.NP_ARRAYS.items() if role in ("scene", "drive")]  # a driven scene
    missed = [k for k in hashed if _fingerprint_with(sim, m.np, k, _changed(m.np[k])) == base]
    missed += [c for c in Model.CONSTANTS if _fingerprint_with(sim, m, c, _changed(getattr(m, c))) == base]
    assert missed == [], f"model arrays or constants left out of the fingerprint: {missed}"
    assert sim.fingerprint() == base


def test_a_snapshot_of_a_scene_with_another_column_value_is_refused(sim):
    snap = sim.get_state()
    t = sim.model.links
    old = t.fat_h
    t.fat_h = _changed(old)
    try:
        with pytest.raises(ValueError, match="another scene"):
            sim.set_state(snap)
    finally:
        t.fat_h = old
    sim.set_state(snap)


def test_attached_to_supports_follows_the_intact_cement_from_the_ceiling():
    """A fixed ceiling cube, two cubes cemented below it in a chain, a third one uncemented:
    the chain hangs from the ceiling; pulling the lower chain cube past d_free detaches it."""
    cube = tc.atoms.cube()
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    ceiling = b.add_atom(cube, position=(0, 0, 0.06), fixed=True)
    c0 = b.add_atom(cube, position=(0, 0, 0.04))
    c1 = b.add_atom(cube, position=(0, 0, 0.02))
    c2 = b.add_atom(cube, position=(0, 0, 0.0))
    b.cement(tc.Cement(stiffness=500.0), contact_distance=0.0105, atom_pairs=[(ceiling, c0), (c0, c1)])
    sim = b.finalize(dt=1e-4, precision="f64", steps_per_launch=1)
    assert sim.attached_to_supports() == [c0, c1]
    assert sim.fragments() == [[c0, c1], [c2]]
    x = sim.positions()
    x[b.atom_masses(c1), 2] -= 0.002  # 20 % stretch: beyond d_free
    sim.set_positions(x, keep_velocities=False)
    sim.step(1)
    assert sim.attached_to_supports() == [c0]
    assert sim.fragments() == [[c0], [c1], [c2]]
    sim.close()


def test_set_positions_keeps_or_zeroes_the_velocities():
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    b.add_mass((0.0, 0.0, 0.0), mass=1.0, velocity=(1.0, 2.0, 3.0))
    b.add_mass((1.0, 0.0, 0.0), mass=1.0, fixed=True)
    sim = b.finalize(dt=1e-3, precision="f64", steps_per_launch=1)
    sim.step(10)
    v = sim.velocities()
    np.testing.assert_allclose(v[0], (1.0, 2.0, 3.0), rtol=1e-12)
    x = sim.positions() + [[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]
    sim.set_positions(x)  # default: velocities kept
    np.testing.assert_allclose(sim.velocities(), v, rtol=1e-9)
    sim.set_positions(x, keep_velocities=False)
    assert np.array_equal(sim.positions(), x) and np.array_equal(sim.velocities(), np.zeros((2, 3)))
    sim.step(100)
    assert np.array_equal(sim.positions(), x)  # at rest it stays where it was put
    sim.close()


def _grounded(ground_stiffness=2e4, friction=0.6, fasten_k=500.0, buffer_k=400.0, radius=None):
    """Two cubes on a ground with friction, the lower one fastened by springs, colliding with a
    buffer law: every part of the environment holds values of its own."""
    b = tc.SceneBuilder()
    low = b.add_atom(tc.atoms.cube(mesh=0.02), position=(0.0, 0.0, 0.011))
    b.add_atom(tc.atoms.cube(mesh=0.02), position=(0.0, 0.0, 0.035))
    b.add_ground(stiffness=ground_stiffness, damping=5.0,
                 friction=tc.DryFriction(static=friction, kinetic=0.5 * friction))
    b.fasten(b.atom_masses(low), stiffness=fasten_k)
    b.enable_collisions(tc.Buffer(stiffness=buffer_k, threshold=0.02), radius=radius)
    return b.finalize(dt=1e-4, precision="f64", threads=1, execution="serial")


def test_the_environment_is_in_the_fingerprint_and_a_snapshot_of_another_ground_is_refused():
    """The ground's bumper and friction, the foundation springs and the contact law and radii
    change how a scene steps, so they change its fingerprint; set_state refuses the snapshot of
    a scene on another ground."""
    base = _grounded()
    fp = base.fingerprint()
    assert _grounded().fingerprint() == fp  # the same scene again: the same fingerprint
    for change in ({"ground_stiffness": 9e4}, {"friction": 0.3}, {"fasten_k": 900.0}, {"buffer_k": 900.0},
                   {"radius": 0.012}):
        other = _grounded(**change)
        assert other.fingerprint() != fp, change
        with pytest.raises(ValueError, match="fingerprint|another scene|differ"):
            other.set_state(base.get_state())
        other.close()
    base.close()
