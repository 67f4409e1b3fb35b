"""Atoms in the Taichi engine (CPU, f64): ring-down to the rest shape, resting under gravity, and
nested stacks that stay stacked.

Time steps are half the engine's stability bound (``max_stable_dt``). The modes that prestress
holds (cube, parallelepiped, lath) and the soft bending of the helix turn links without
stretching them, so the links' dashpots do not damp them: the scenes use a medium viscosity
``c`` that damps critically the slowest non-rigid mode, ``c = 2 m omega`` with
``omega = sqrt(lambda_7 / m)`` from the linear analysis, and run ``RING_PERIODS / omega``
seconds. Each scene holds several atoms side by side (no contacts between them) so that one
Taichi compilation serves them all.

Supports under gravity: the volumic blocks stand with their bottom masses fixed; the lath stands
on its long edge with that edge fixed (its plane vertical, so the load lies in its stiff plane;
like any board on edge it would topple if pushed sideways); the helix lies on its side with the
masses of its lower side fixed.
"""

import math

import numpy as np
import pytest

import tcement as tc
import tcement.atoms as A
from tcement.atoms import analysis, stacking

NAMES = ["cube", "parallelepiped", "lego", "hex_compact", "hex_autopiled", "hex_triple", "lath", "helix"]
RING_PERIODS = 9.0  # decay e^-9 of the slowest mode at critical damping

# z -> x (lay the helix down), y -> z (stand the lath on its long edge)
LAY_DOWN = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
STAND_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@pytest.fixture(scope="module")
def atoms():
    return {name: f() for name, f in A.catalog().items()}


def kabsch_rms(x, ref):
    """RMS distance between x and ref (n, 3) after the best rigid motion of x onto ref."""
    xc = x - x.mean(axis=0)
    rc = ref - ref.mean(axis=0)
    U, _, Vt = np.linalg.svd(xc.T @ rc)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.diag([1.0, 1.0, d])
    R = U @ D @ Vt  # x @ R ~ ref
    return float(np.sqrt(np.mean(np.sum((xc @ R - rc) ** 2, axis=1))))


def slowest(atom):
    """omega_7 (rad/s) of the free atom."""
    K = analysis.stiffness_matrix(atom.positions, atom.links, atom.rest_lengths, atom.stiffness)
    lam7 = np.sort(np.linalg.eigvalsh(K))[6]
    return math.sqrt(lam7 / float(atom.masses.mean()))


def test_kabsch_removes_rigid_motion(atoms):
    a = atoms["hex_triple"]
    c, s_ = math.cos(1.1), math.sin(1.1)
    R = np.array([[1.0, 0, 0], [0, c, -s_], [0, s_, c]])
    assert kabsch_rms(a.transformed(R, (0.3, -2.0, 5.0)), a.positions) < 1e-12
    assert kabsch_rms(a.positions * 1.01, a.positions) > 1e-5


def test_add_to_places_the_atom(atoms):
    a = atoms["lego"]
    c, s_ = math.cos(0.7), math.sin(0.7)
    R = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1.0]])
    b = tc.SceneBuilder()
    tc_first = b.add_masses(np.zeros((2, 3)), 1.0)
    ids, lids = a.add_to(b, rotation=R, position=(1.0, 2.0, 3.0))
    assert list(ids) == list(range(2, 2 + a.n_masses)) and len(tc_first) == 2
    np.testing.assert_allclose(b.positions()[ids], a.transformed(R, (1.0, 2.0, 3.0)))
    t = b.link_table()
    np.testing.assert_array_equal(t.pairs[lids], ids[a.links])
    np.testing.assert_allclose(t.rest[lids], a.rest_lengths)
    np.testing.assert_allclose(t.k[lids], a.stiffness)
    np.testing.assert_allclose(t.z[lids], a.damping)
    assert len(set(b.atom_ids()[ids].tolist())) == 1  # one atom id for the whole block


def simulate(builder, seconds):
    dt = 0.5 * tc.Simulation.stability_report(builder).dt_max
    sim = builder.finalize(dt=dt, precision="f64", arch="cpu")
    assert dt <= sim.max_stable_dt()
    sim.step(int(math.ceil(seconds / dt)))
    x = sim.positions()
    sim.close()
    return x


# Each scene below holds all eight atoms side by side (they do not interact: no contacts), so
# that one Taichi compilation serves them all. The medium viscosity damps the slowest of them
# (the helix) critically; every other mode then decays at least as fast.
SPACING = np.array([0.5, 0.0, 0.0])  # m between atoms


def _scene_damping(atoms):
    w = min(slowest(a) for a in atoms.values())
    m = float(np.mean([a.masses.mean() for a in atoms.values()]))
    return 2.0 * m * w, RING_PERIODS / w


@pytest.fixture(scope="module")
def ring_down(atoms):
    """name -> (kicked positions, final positions) of each atom, perturbed by 1% of its size."""
    c, seconds = _scene_damping(atoms)
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0), medium_damping=c)
    rng = np.random.default_rng(7)
    placed = {}
    for k, (name, a) in enumerate(atoms.items()):
        dirs = rng.normal(size=a.positions.shape)
        dirs /= np.linalg.norm(dirs, axis=1)[:, None]
        kick = 0.01 * a.size() * dirs
        ids, _ = a.add_to(b, position=k * SPACING)
        b.set_positions(ids, a.positions + k * SPACING + kick)
        placed[name] = (ids, a.positions + kick)
    x = simulate(b, seconds)
    return {name: (kicked, x[ids]) for name, (ids, kicked) in placed.items()}


@pytest.mark.parametrize("name", NAMES)
def test_ring_down_to_rest_shape(atoms, ring_down, name):
    a = atoms[name]
    kicked, x = ring_down[name]
    assert kabsch_rms(kicked, a.positions) > 3e-3 * a.size()
    assert np.all(np.isfinite(x))
    rms = kabsch_rms(x, a.positions)
    assert rms < 1e-3 * a.size(), f"{name}: RMS shape error {rms / a.size():.2e} of its size"


def _supported(name, a):
    """(rotation, fixed mask) of the atom resting on fixed supports."""
    if name == "lath":  # on its long edge, the lower edge held (in-plane load: the board's plane)
        fixed = np.zeros(a.n_masses, bool)
        fixed[a.anchors["row0"]] = True
        return STAND_UP, fixed
    if name == "helix":  # lying on its side, the masses of its lower side held
        z = a.transformed(LAY_DOWN)[:, 2]
        return LAY_DOWN, z < z.min() + 0.3 * a.mesh
    fixed = np.zeros(a.n_masses, bool)
    fixed[a.anchors["bottom"]] = True
    return None, fixed


@pytest.fixture(scope="module")
def resting(atoms):
    """name -> (rest positions, settled positions, fixed mask) under gravity on fixed supports."""
    c, seconds = _scene_damping(atoms)
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=c)
    placed = {}
    for k, (name, a) in enumerate(atoms.items()):
        rot, fixed = _supported(name, a)
        ids, _ = a.add_to(b, rotation=rot, position=k * SPACING, fixed=fixed)
        placed[name] = (ids, a.transformed(rot), fixed)
    x = simulate(b, seconds)
    return {name: (rest, x[ids] - k * SPACING, fixed)
            for k, (name, (ids, rest, fixed)) in enumerate(placed.items())}


@pytest.mark.parametrize("name", NAMES)
def test_resting_under_gravity_deforms_little(atoms, resting, name):
    a = atoms[name]
    rest, x, fixed = resting[name]
    dev = np.linalg.norm(x - rest, axis=1)
    assert np.all(dev[fixed] < 1e-12)
    assert dev.max() < 0.02 * a.size(), f"{name}: sags {dev.max() / a.size():.2%} of its size"
    assert dev.max() > 0.0


def _nest_pairs(a, offset):
    """(i_lower, j_upper, distance) of the nesting pairs: closer than 1.2 mesh when nested."""
    d = np.linalg.norm(a.positions[:, None] - (a.positions + offset)[None], axis=2)
    i, j = np.nonzero(d < 1.2 * a.mesh)
    return i, j, d[i, j]


def _stack_omega(a, offset, fixed):
    """Slowest angular frequency (rad/s) of the two-atom stack, its contacts taken as springs."""
    n = a.n_masses
    i, j, d = _nest_pairs(a, offset)
    x = np.vstack([a.positions, a.positions + offset])
    pairs = np.vstack([a.links, a.links + n, np.column_stack([i, j + n])])
    rest = np.concatenate([a.rest_lengths, a.rest_lengths, d])
    k = np.concatenate([a.stiffness, a.stiffness, np.full(len(i), a.stiffness[0])])
    K = analysis.stiffness_matrix(x, pairs, rest, k)
    free = np.repeat(~np.concatenate([fixed, np.zeros(n, bool)]), 3)
    lam = np.linalg.eigvalsh(K[np.ix_(free, free)])[0]
    return math.sqrt(lam / float(a.masses.mean()))


STACKED = ["lego", "hex_autopiled"]
NUDGE = np.array([0.1, -0.08, 0.0])  # mesh lengths off the nest, for the upper copy
STACK_SECONDS = 1.0


@pytest.fixture(scope="module")
def stacks(atoms):
    """Two copies of each stackable atom, the lower one's bottom fixed, the upper one placed
    0.13 mesh off its nest. Contacts are temporary visco-elastic buffers on the nesting pairs
    (threshold: their nested distance) until the engine's own contacts are used here. The
    stacks' slowest mode (the upper block rocking on the lower one) sets the medium viscosity:
    its unloaded estimate (~23 rad/s) is stiffer than the loaded nest (its compressed contacts
    soften it), so the medium gets 0.3 of that estimate's critical value and the scene runs
    STACK_SECONDS. Returns name -> (lower final, upper final)."""
    setups = {}
    for name in STACKED:
        a = atoms[name]
        fixed = np.zeros(a.n_masses, bool)
        fixed[a.anchors["bottom"]] = True
        setups[name] = (a, stacking.stack_offset(a), fixed)
    w = min(_stack_omega(a, off, fixed) for a, off, fixed in setups.values())
    m = float(np.mean([a.masses.mean() for a, _, _ in setups.values()]))
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=0.3 * 2.0 * m * w)
    placed = {}
    for k, (name, (a, off, fixed)) in enumerate(setups.items()):
        base = k * SPACING
        lower, _ = a.add_to(b, position=base, fixed=fixed)
        upper, _ = a.add_to(b, position=base + off + NUDGE * a.mesh)
        i, j, d = _nest_pairs(a, off)
        contact = tc.ViscoElasticBuffer(stiffness=float(a.stiffness[0]), threshold=d * (1 + 1e-9),
                                        damping=float(a.damping[0]))
        b.add_links(np.column_stack([lower[i], upper[j]]), contact)
        placed[name] = (lower, upper, base)
    x = simulate(b, STACK_SECONDS)
    return {name: (x[lower] - base, x[upper] - base) for name, (lower, upper, base) in placed.items()}


@pytest.mark.parametrize("name", STACKED)
def test_two_stacked_atoms_stay_stacked_and_aligned(atoms, stacks, name):
    a = atoms[name]
    off = stacking.stack_offset(a)
    xl, xu = stacks[name]
    # both blocks keep their shape; the upper one sits on the lower one, back in line with it
    assert kabsch_rms(xu, a.positions + off) < 0.02 * a.size()
    assert kabsch_rms(xl, a.positions) < 0.02 * a.size()
    shift = xu.mean(axis=0) - (a.positions + off).mean(axis=0)
    assert np.hypot(shift[0], shift[1]) < 0.01 * a.mesh, shift / a.mesh
    assert -0.15 * a.mesh < shift[2] < 0.0, shift / a.mesh  # rests, slightly pressed in
