"""Atom library (pure numpy, float64): counts, lengths, prestress, rigidity, stacking, transforms."""

import math

import numpy as np
import pytest

import tcement.atoms as A
from tcement.atoms import analysis, stacking
from tcement.atoms.base import Atom, rigidity_matrix
from tcement.atoms.volumic import HCP_LAYER, HEX_TRIPLE_LINK_NOTE, HEX_TRIPLE_PAPER_LINKS

S2, S3, S5, S17, S83 = math.sqrt(2), math.sqrt(3), math.sqrt(5), math.sqrt(17), math.sqrt(8 / 3)

# name: (masses, links, distinct geometric lengths in mesh units)
EXPECTED = {
    "cube": (8, 16, [1, S3]),
    "parallelepiped": (45, 160, [1, S3]),
    "lego": (53, 192, [1, S3]),
    "hex_compact": (17, 61, [1, S2, S83]),
    "hex_autopiled": (20, 70, [1, S2, S83]),
    # paper: 191 links; no natural rule gives it, see HEX_TRIPLE_LINK_NOTE (merged rule: 202)
    "hex_triple": (52, 202, [1, S2, S83]),
    "lath": (12, 38, [1, S2, S5, S17]),
}

NAMES = ["cube", "parallelepiped", "lego", "hex_compact", "hex_autopiled", "hex_triple", "lath", "helix"]


@pytest.fixture(scope="module")
def atoms():
    return {name: f() for name, f in A.catalog().items()}


def test_catalog_names():
    assert list(A.catalog()) == NAMES
    for name, f in A.catalog().items():
        assert f().name == name


@pytest.mark.parametrize("name", list(EXPECTED))
def test_counts_and_lengths(atoms, name):
    a = atoms[name]
    n, nl, lengths = EXPECTED[name]
    assert a.n_masses == n
    assert a.n_links == nl
    np.testing.assert_allclose(a.distinct_lengths(), lengths, atol=1e-9)
    assert a.positions.shape == (n, 3) and a.positions.dtype == np.float64
    assert a.masses.shape == (n,) and a.links.shape == (nl, 2) and a.links.dtype == np.int64
    for arr in (a.rest_lengths, a.geometric_lengths, a.stiffness, a.damping):
        assert arr.shape == (nl,) and arr.dtype == np.float64
    assert np.all(a.links[:, 0] < a.links[:, 1])
    assert len({tuple(p) for p in a.links.tolist()}) == nl
    np.testing.assert_allclose(a.geometric_lengths, a.lengths(), rtol=1e-12)
    assert len(a.distinct_lengths()) == len(lengths)


def test_paper_counts_of_the_hexagonal_links(atoms):
    hc = atoms["hex_compact"]
    L = np.round(hc.geometric_lengths / hc.mesh, 6)
    assert (np.sum(L == 1.0), np.sum(L == round(S2, 6)), np.sum(L == round(S83, 6))) == (42, 12, 7)
    # the key adds 3 masses with their 3 unit links down each
    ha = atoms["hex_autopiled"]
    key = ha.anchors["key"]
    assert len(key) == 3
    for k in key:
        mine = ha.links[(ha.links == k).any(axis=1)]
        assert len(mine) == 3
        np.testing.assert_allclose(ha.geometric_lengths[(ha.links == k).any(axis=1)], ha.mesh)


def test_hex_triple_documents_its_link_count(atoms):
    ht = atoms["hex_triple"]
    assert HEX_TRIPLE_PAPER_LINKS == 191
    assert "202" in HEX_TRIPLE_LINK_NOTE and "191" in HEX_TRIPLE_LINK_NOTE
    assert ht.n_links - HEX_TRIPLE_PAPER_LINKS == 11
    # built from three auto-piled blocks sharing 4 masses per junction
    blocks = [set(ht.anchors[f"block{b}"].tolist()) for b in range(3)]
    assert all(len(b) == 20 for b in blocks)
    assert len(blocks[0] & blocks[1]) == 4 and len(blocks[1] & blocks[2]) == 4 and not blocks[0] & blocks[2]
    assert len(ht.anchors["key"]) == 9


def test_lath_link_families(atoms):
    a = atoms["lath"]
    L = a.geometric_lengths / a.mesh
    counts = [int(np.sum(np.isclose(L, v))) for v in (1, S2, S5, S17)]
    assert counts == [16, 10, 8, 4]
    assert np.allclose(a.positions[:, 2], 0.0)


@pytest.mark.parametrize("n", [5, 7, 20, 100])
def test_helix_counts(n):
    a = A.helix(n_masses=n)
    assert a.n_masses == n and a.n_links == 3 * n - 5
    assert list(A.helix().anchors["prestress_ends"]) == [0, 99]
    assert A.helix().n_masses == 100
    # all chain links are one mesh long: regular tetrahedra
    L = a.geometric_lengths / a.mesh
    assert np.sum(np.isclose(L, 1.0)) == 3 * n - 6
    # each group of 4 consecutive masses is a regular tetrahedron
    for i in range(n - 3):
        p = a.positions[i:i + 4] / a.mesh
        d = np.linalg.norm(p[:, None] - p[None], axis=2)[np.triu_indices(4, 1)]
        np.testing.assert_allclose(d, 1.0, atol=1e-12)


def test_scaling_with_mesh_and_mass():
    a = A.cube(mesh=0.05, mass=0.2, stiffness=3000.0, damping=2.0)
    np.testing.assert_allclose(a.distinct_lengths(), [1, S3], atol=1e-9)
    np.testing.assert_allclose(a.size(), 0.05 * S3)
    assert np.all(a.masses == 0.2) and np.all(a.stiffness == 3000.0) and np.all(a.damping == 2.0)
    assert a.mesh == 0.05 and math.isclose(a.total_mass, 1.6)
    b = A.cube()
    np.testing.assert_allclose(a.positions, b.positions * 5.0)
    np.testing.assert_allclose(a.rest_lengths / a.geometric_lengths, b.rest_lengths / b.geometric_lengths)


# --------------------------------------------------------------------------- prestress
@pytest.mark.parametrize("name", NAMES)
def test_prestress_keeps_the_drawn_shape_in_equilibrium(atoms, name):
    a = atoms[name]
    t = a.stiffness * (a.geometric_lengths - a.rest_lengths)  # tension > 0
    R = rigidity_matrix(a.positions, a.links)
    resid = R.T @ t
    assert np.max(np.abs(resid)) < 1e-9 * max(np.max(np.abs(t)), 1e-300)
    strain = np.abs(a.geometric_lengths - a.rest_lengths) / a.geometric_lengths
    assert math.isclose(strain.max(), a.prestress, rel_tol=1e-9)


def test_cube_prestress_signs(atoms):
    a = atoms["cube"]
    L = a.geometric_lengths / a.mesh
    edges, diags = np.isclose(L, 1.0), np.isclose(L, S3)
    assert np.all(a.rest_lengths[edges] < a.geometric_lengths[edges])  # tension: rest short
    assert np.all(a.rest_lengths[diags] > a.geometric_lengths[diags])  # compression: rest long
    np.testing.assert_allclose(1 - a.rest_lengths[edges] / a.geometric_lengths[edges], 0.01)
    # the diagonals' length change is sqrt 3 times the edges' (equilibrium at a corner)
    de = np.mean(a.geometric_lengths[edges] - a.rest_lengths[edges])
    dd = np.mean(a.rest_lengths[diags] - a.geometric_lengths[diags])
    assert math.isclose(dd / de, S3, rel_tol=1e-9)


def test_zero_prestress_gives_geometric_lengths():
    a = A.parallelepiped(prestress=0.0)
    np.testing.assert_array_equal(a.rest_lengths, a.geometric_lengths)


def test_stiffness_matrix_two_masses():
    # one link along x, stretched: k on the axis, tension/d across it
    x = np.array([[0.0, 0, 0], [2.0, 0, 0]])
    K = analysis.stiffness_matrix(x, [[0, 1]], [1.5], [10.0])
    f_over_d = 10.0 * 0.5 / 2.0
    block = np.diag([10.0, f_over_d, f_over_d])
    np.testing.assert_allclose(K[:3, :3], block)
    np.testing.assert_allclose(K[:3, 3:], -block)
    np.testing.assert_allclose(K, K.T)


def test_stiffness_matrix_is_the_energy_hessian():
    a = A.hex_compact(prestress=0.05)
    rng = np.random.default_rng(0)
    x0 = a.positions + rng.normal(scale=1e-3 * a.mesh, size=a.positions.shape)

    def energy(flat):
        d = a.lengths(flat.reshape(-1, 3))
        return 0.5 * np.sum(a.stiffness * (d - a.rest_lengths) ** 2)

    K = analysis.stiffness_matrix(x0, a.links, a.rest_lengths, a.stiffness)
    v = rng.normal(size=x0.size)
    h = 1e-6 * a.mesh
    f0 = x0.reshape(-1)
    second = (energy(f0 + h * v) - 2 * energy(f0) + energy(f0 - h * v)) / h**2
    assert math.isclose(second, v @ K @ v, rel_tol=1e-4)


@pytest.mark.parametrize("name", analysis.RIGID_ATOMS)
def test_prestressed_atoms_are_rigid(atoms, name):
    assert analysis.zero_modes(atoms[name]) == (6, 0)


@pytest.mark.parametrize("name,mechanisms", sorted(analysis.NEEDS_PRESTRESS.items()))
def test_which_atoms_need_prestress(atoms, name, mechanisms):
    a = atoms[name]
    assert analysis.zero_modes(a, prestressed=False) == (6 + mechanisms, 0)
    # the opposite sign turns the mechanisms into unstable modes
    assert analysis.zero_modes(a, prestressed="reversed") == (6, mechanisms)


@pytest.mark.parametrize("name", ["lego", "hex_compact", "hex_autopiled", "hex_triple", "helix"])
def test_rigid_without_prestress(atoms, name):
    assert analysis.zero_modes(atoms[name], prestressed=False) == (6, 0)


def test_helix_prestressing_link_is_a_strut(atoms):
    a = atoms["helix"]
    e = np.flatnonzero((a.links[:, 0] == 0) & (a.links[:, 1] == a.n_masses - 1))
    assert len(e) == 1
    assert a.rest_lengths[e[0]] > a.geometric_lengths[e[0]]
    assert analysis.zero_modes(a, prestressed="reversed")[1] > 0  # as a string the stem buckles


def test_report_matches_recomputation():
    rows = analysis.eigen_table()
    assert analysis.format_table(rows) == analysis.REPORT_TABLE.rstrip("\n")
    assert analysis.REPORT.startswith(analysis.REPORT_TABLE)


def test_static_sag_is_small(atoms):
    for name in ("cube", "parallelepiped", "lego", "hex_compact", "hex_autopiled", "hex_triple"):
        a = atoms[name]
        assert analysis.static_deflection(a, a.anchors["bottom"]) < 0.02 * a.size(), name


# --------------------------------------------------------------------------- transforms
def test_transformed(atoms):
    a = atoms["lego"]
    c, s = math.cos(0.3), math.sin(0.3)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    p = a.transformed(R, (1.0, 2.0, 3.0))
    np.testing.assert_allclose(p, a.positions @ R.T + [1.0, 2.0, 3.0])
    np.testing.assert_allclose(a.lengths(p), a.geometric_lengths, rtol=1e-12)
    np.testing.assert_array_equal(a.transformed(), a.positions)
    q = a.transformed(position=(0.0, 0.0, 1.0))
    np.testing.assert_allclose(q - a.positions, np.tile([0, 0, 1.0], (a.n_masses, 1)))
    assert a.transformed() is not a.positions


@pytest.mark.parametrize("bad", [np.eye(2), np.diag([1.0, 1.0, -1.0]), 2 * np.eye(3), "x",
                                 np.full((3, 3), np.nan)])
def test_transformed_rejects_bad_rotation(atoms, bad):
    with pytest.raises(ValueError):
        atoms["cube"].transformed(bad)


def test_transformed_rejects_bad_position(atoms):
    with pytest.raises(ValueError):
        atoms["cube"].transformed(position=(1.0, 2.0))
    with pytest.raises(ValueError):
        atoms["cube"].transformed(position=(1.0, np.inf, 0.0))


def test_size_and_anchors(atoms):
    assert math.isclose(atoms["cube"].size(), 0.01 * S3)
    assert math.isclose(atoms["parallelepiped"].size(), 0.01 * math.sqrt(4 + 4 + 16))
    lego = atoms["lego"]
    assert len(lego.anchors["studs"]) == 8 and len(lego.anchors["bottom"]) == 15
    assert np.all(lego.positions[lego.anchors["bottom"], 2] == 0.0)
    for name in ("cube", "parallelepiped", "lego", "hex_compact", "hex_autopiled", "hex_triple"):
        a = atoms[name]
        assert math.isclose(a.positions[:, 2].min(), 0.0, abs_tol=1e-15)
        assert np.allclose(a.positions[a.anchors["bottom"], 2], 0.0)


# --------------------------------------------------------------------------- stacking
def _inside_hull(points, hull_points):
    from scipy.spatial import Delaunay

    return Delaunay(hull_points).find_simplex(points, tol=1e-12) >= 0


@pytest.mark.parametrize("name", ["lego", "hex_autopiled", "hex_triple", "hex_compact"])
def test_stack_offset_nests(atoms, name):
    a = atoms[name]
    off = stacking.stack_offset(a)
    upper = a.positions + off
    dmin, contacts = stacking.nesting_contacts(a.positions, upper, a.mesh)
    assert math.isclose(dmin, a.mesh, rel_tol=1e-9)
    assert not np.any(_inside_hull(upper, a.positions))
    assert not np.any(_inside_hull(a.positions, upper))
    if name == "lego":
        # each stud touches the 4 corners of a hollow of the upper brick's bottom face
        studs = a.anchors["studs"]
        assert len(contacts) == 4 * len(studs)
        assert set(contacts[:, 0].tolist()) == set(studs.tolist())
        assert set(contacts[:, 1].tolist()) <= set(a.anchors["bottom"].tolist())
        np.testing.assert_allclose(off, [0, 0, (2 + S2) * a.mesh])
    elif name in ("hex_autopiled", "hex_triple"):
        key = a.anchors["key"]
        assert len(contacts) == 3 * len(key)
        assert set(contacts[:, 0].tolist()) == set(key.tolist())
        assert set(contacts[:, 1].tolist()) <= set(a.anchors["bottom"].tolist())
        np.testing.assert_allclose(off, [0, 0, 4 * HCP_LAYER * a.mesh])
    else:
        # the shifted bottom hexagon: its centre and 2 vertices sit in hollows (3 contacts each),
        # the overhanging vertices touch 2 or 1 masses of the top hexagon: 15 contacts in all
        assert len(contacts) == 15
        assert set(contacts[:, 1].tolist()) == set(a.anchors["bottom"].tolist())


def test_stack_offset_face_on_face_and_refusal(atoms):
    for name in ("cube", "parallelepiped", "lath"):
        a = atoms[name]
        dmin, _ = stacking.nesting_contacts(a.positions, a.positions + stacking.stack_offset(a), a.mesh)
        assert math.isclose(dmin, a.mesh, rel_tol=1e-9)
    with pytest.raises(ValueError):
        stacking.stack_offset(atoms["helix"])


def test_column_offsets(atoms):
    a = atoms["hex_triple"]
    col = stacking.column_offsets(a, 4)
    assert col.shape == (4, 3)
    np.testing.assert_allclose(col[3], 3 * stacking.stack_offset(a))
    with pytest.raises(ValueError):
        stacking.column_offsets(a, 0)


def test_running_bond(atoms):
    a = atoms["lego"]
    offs = stacking.running_bond_offsets(a, per_row=4, rows=3)
    assert offs.shape == (12, 3)
    pts = [a.positions + o for o in offs]
    allp = np.vstack(pts)
    # no two bricks closer than one mesh length, no overlap
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            dmin, _ = stacking.nesting_contacts(pts[i], pts[j], a.mesh)
            assert dmin > a.mesh * (1 - 1e-9)
    # every stud of rows 0 and 1 is covered: 4 masses of the row above at exactly one mesh length
    rows = np.repeat(np.arange(3), 4)
    for b in range(8):
        upper = np.vstack([pts[j] for j in range(12) if rows[j] == rows[b] + 1])
        for s in a.anchors["studs"]:
            stud = pts[b][s]
            d = np.linalg.norm(upper - stud, axis=1)
            # studs under the ends of a row may lack one side; inside the wall all 4 are there
            x = stud[0] / a.mesh
            x_lo, x_hi = upper[:, 0].min() / a.mesh, upper[:, 0].max() / a.mesh
            if x_lo < x < x_hi:
                assert np.sum(np.isclose(d, a.mesh)) == 4, (b, s)
    # rows alternate by 2 mesh lengths
    np.testing.assert_allclose(offs[4, 0] - offs[0, 0], 2 * a.mesh)
    assert allp.shape == (12 * 53, 3)
    with pytest.raises(ValueError):
        stacking.running_bond_offsets(a, 4, 3, shift=2.5)
    with pytest.raises(ValueError):
        stacking.running_bond_offsets(atoms["cube"], 4, 3)
    with pytest.raises(ValueError):
        stacking.running_bond_offsets(a, 0, 3)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("kw", [{"mesh": 0.0}, {"mesh": -1.0}, {"mass": 0.0}, {"mass": float("nan")},
                                {"stiffness": -5.0}, {"stiffness": 0.0}, {"damping": -0.1},
                                {"prestress": -0.01}, {"prestress": 0.5}, {"mesh": "big"},
                                {"mass": True}])
def test_bad_parameters_raise(name, kw):
    with pytest.raises(ValueError):
        A.catalog()[name](**kw)


@pytest.mark.parametrize("n", [4, 0, -3, 2.5, "100", True])
def test_bad_helix_size(n):
    with pytest.raises(ValueError):
        A.helix(n_masses=n)


def test_factories_take_keywords_only_parameters_with_defaults():
    import inspect

    for name, f in A.catalog().items():
        sig = inspect.signature(f)
        assert all(p.default is not inspect.Parameter.empty for p in sig.parameters.values()), name
        assert {"mesh", "mass", "stiffness", "damping", "prestress"} <= set(sig.parameters), name


def _atom_kwargs(**over):
    kw = dict(name="t", positions=np.array([[0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]]), masses=1.0,
              links=np.array([[0, 1], [0, 2], [1, 2]]), rest_lengths=1.0, geometric_lengths=None,
              stiffness=1.0, damping=0.0, mesh=1.0)
    kw.update(over)
    return kw


def test_atom_validation():
    a = Atom(**_atom_kwargs())
    assert a.n_masses == 3 and a.masses.shape == (3,)
    np.testing.assert_allclose(a.geometric_lengths, [1, 1, S2])
    bad = [
        {"positions": np.zeros((3, 2))},
        {"positions": np.array([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]])},
        {"masses": [1.0, 1.0]},
        {"masses": -1.0},
        {"links": np.array([[1, 0], [0, 2], [1, 2]])},
        {"links": np.array([[0, 1], [0, 1], [1, 2]])},
        {"links": np.array([[0, 5], [0, 2], [1, 2]])},
        {"links": np.array([0, 1, 2])},
        {"rest_lengths": [1.0, 1.0]},
        {"rest_lengths": 0.0},
        {"stiffness": [1.0, -1.0, 1.0]},
        {"damping": -1.0},
        {"mesh": 0.0},
        {"name": ""},
        {"anchors": {"top": [7]}},
    ]
    for over in bad:
        with pytest.raises(ValueError):
            Atom(**_atom_kwargs(**over))


def test_table_for_the_cli():
    rows = A.table()
    assert [r["name"] for r in rows] == NAMES
    by = {r["name"]: r for r in rows}
    for name, (n, nl, lengths) in EXPECTED.items():
        assert by[name]["masses"] == n and by[name]["links"] == nl
        np.testing.assert_allclose(by[name]["distinct_lengths"], lengths, atol=1e-5)
    assert by["helix"]["masses"] == 100
    text = A.format_counts(rows)
    assert "hex_triple" in text and "202" in text
