"""Meshes filled with atoms (tcement.mesh, SceneBuilder.add_mesh, scene.meshes) and the two vases.

Geometry is checked against closed forms: a convex mesh's inside is the intersection of its
faces' half-spaces, a box of whole lattice cells holds exactly volume / cell volume atoms, and
the distance of a point inside a fine icosphere to its surface is its radius less |x| (up to
the facets' sag). The vase configs run through tcement.run.run at their dt and at dt/2,
shortened to just after the impact has played out.
"""

import csv
import inspect
from pathlib import Path

import numpy as np
import pytest
import trimesh

import tcement as tc
from tcement import mesh as M
from tcement.cli import main

ROOT = Path(__file__).resolve().parents[1]


def halfspace_inside(m, pts):
    """Strictly inside a convex closed mesh: behind every face plane."""
    n = m.face_normals
    d = np.einsum("ij,ij->i", n, m.triangles[:, 0])
    return np.all(pts @ n.T < d[None, :] - 1e-12, axis=1)


def lattice_points(m, atom, thickness=None, watertight=True):
    """Every lattice point of ``atom`` over ``m``'s bounding box (as voxelize lays them)."""
    pitch = M.lattice_pitch(atom)
    lo, hi = m.bounds
    if not watertight:
        lo, hi = lo - thickness / 2, hi + thickness / 2
    n = np.maximum(1, np.ceil((hi - lo) / pitch - 1e-9)).astype(int)
    c = 0.5 * (lo + hi)
    axes = [c[d] + (np.arange(n[d]) - 0.5 * (n[d] - 1)) * pitch[d] for d in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def test_add_mesh_signature_is_the_issue_s():
    sig = inspect.signature(tc.SceneBuilder.add_mesh)
    got = [(p.name, p.default) for p in sig.parameters.values()]
    assert got == [("self", inspect._empty), ("mesh", inspect._empty), ("atom", inspect._empty),
                   ("position", (0, 0, 0)), ("rotation", None), ("scale", 1.0), ("fill", "solid"),
                   ("thickness", None), ("density", None), ("fixed", False)]


def test_lattice_pitch_of_each_tiling_atom_and_refusals():
    mesh = 0.01
    want = {"cube": (2, 2, 2), "parallelepiped": (3, 3, 5), "lego": (5, 3, 2 + np.sqrt(2)), "lath": (6, 2, 1)}
    for name, p in want.items():
        assert np.allclose(M.lattice_pitch(tc.atoms.catalog()[name](mesh=mesh)), np.array(p) * mesh)
    for name in ("hex_compact", "hex_autopiled", "hex_triple", "helix"):
        with pytest.raises(M.MeshError, match="does not tile space"):
            M.lattice_pitch(tc.atoms.catalog()[name]())


@pytest.mark.parametrize("name", ["cube", "parallelepiped", "lego", "lath"])
def test_tiling_atoms_touch_at_one_mesh_and_never_overlap(name):
    """Neighbouring atoms of a filled box face each other one mesh length apart, so the default
    cement (contact distance 1.05 mesh) binds them, and no two masses come closer."""
    atom = tc.atoms.catalog()[name](mesh=0.01)
    pitch = M.lattice_pitch(atom)
    b = tc.SceneBuilder()
    ids = b.add_mesh(M.box(3 * pitch), atom)
    assert len(ids) == 27
    x, at = b.positions(), b.atom_ids()
    from scipy.spatial import cKDTree
    pairs = cKDTree(x).query_pairs(1.05 * atom.mesh, output_type="ndarray")
    other = pairs[at[pairs[:, 0]] != at[pairs[:, 1]]]
    d = np.linalg.norm(x[other[:, 0]] - x[other[:, 1]], axis=1)
    assert len(other) and d.min() > atom.mesh * (1 - 1e-9)
    touching = {tuple(sorted((int(at[i]), int(at[j])))) for i, j in other}
    assert len(touching) == 54  # 3 x 3 x 3 atoms: 3 * 2 * 9 face neighbours


def test_sphere_ten_atoms_across_count_and_mass_from_density():
    atom = tc.atoms.cube(mesh=0.01)  # pitch 0.02 m
    m = M.sphere(radius=0.1, subdivisions=4)  # 10 atoms across
    b = tc.SceneBuilder()
    ids = b.add_mesh(m, atom, density=2500.0)
    cell = 0.02 ** 3
    expect = m.volume / cell
    assert abs(len(ids) - expect) / expect < 0.10, (len(ids), expect)
    # every atom weighs density x its cell, all masses of an atom alike
    assert b.masses().sum() == pytest.approx(2500.0 * cell * len(ids), rel=1e-12)
    assert b.masses().sum() == pytest.approx(2500.0 * m.volume, rel=0.10)
    assert np.allclose(b.masses(), 2500.0 * cell / 8)
    # without density: the atom's own masses
    b2 = tc.SceneBuilder()
    b2.add_mesh(m, atom)
    assert np.all(b2.masses() == atom.masses[0])


@pytest.mark.parametrize("name,cells", [("cube", (4, 6, 3)), ("parallelepiped", (2, 3, 2)), ("lego", (2, 2, 3))])
def test_box_of_whole_cells_holds_volume_over_cell_volume_atoms(name, cells):
    atom = tc.atoms.catalog()[name](mesh=0.01)
    pitch = M.lattice_pitch(atom)
    ext = np.array(cells) * pitch
    vox = M.voxelize(M.box(ext), atom)
    assert vox.count == int(np.prod(ext) / vox.cell_volume + 0.5) == int(np.prod(cells))
    # a box a little smaller than whole cells loses whole layers only
    vox2 = M.voxelize(M.box(ext * 0.97), atom)
    assert vox2.count == int(np.prod(cells))


@pytest.mark.parametrize("shape", ["sphere", "box", "rotated box"])
def test_every_atom_centre_is_inside_and_every_inside_cell_is_filled(shape):
    atom = tc.atoms.cube(mesh=0.01)
    if shape == "sphere":
        m = M.sphere(radius=0.083, subdivisions=2)
    elif shape == "box":
        m = M.box((0.13, 0.071, 0.09))
    else:
        m = M.box((0.13, 0.071, 0.09))
        m.apply_transform(trimesh.transformations.rotation_matrix(0.7, (1.0, 2.0, 0.5)))
    vox = M.voxelize(m, atom)
    assert np.all(halfspace_inside(m, vox.centres))
    grid = lattice_points(m, atom)
    assert halfspace_inside(m, grid).sum() == vox.count


@pytest.mark.parametrize("flip", [False, True])
def test_tie_rules_on_the_faces_of_a_box(flip):
    """Lattice points exactly on the faces of a box (and columns along its faces' diagonals):
    a crossing at a point's height counts as below it, so the bottom face is inside and the top
    face outside; a column on an edge belongs to the counter-clockwise triangle that owns it
    (the edge going up or going left), so the faces x = hi and y = hi are inside, x = lo and
    y = lo outside. Every point strictly inside is inside, whatever the faces' orientation."""
    m = M.box((2.0, 2.0, 2.0))
    m.apply_translation((0.5, -0.25, 0.75))  # faces at x -0.5, 1.5; y -1.25, 0.75; z -0.25, 1.75
    faces = m.faces[:, ::-1] if flip else m.faces
    g = np.arange(-2.0, 2.01, 0.25)  # steps of 1/4: every face and diagonal crossing is exact
    ins = M.inside_lattice(m.vertices, faces, g, g, g)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    between = lambda a, lo, hi: (a > lo) & (a < hi)  # noqa: E731
    core = between(X, -0.5, 1.5) & between(Y, -1.25, 0.75)
    assert np.all(ins[core & between(Z, -0.25, 1.75)])
    assert np.all(ins[core & (Z == -0.25)]), "the bottom face must be inside"
    assert not np.any(ins[core & (Z == 1.75)]), "the top face must be outside"
    mid = between(Z, -0.25, 1.75)
    assert np.all(ins[(X == 1.5) & between(Y, -1.25, 0.75) & mid]), "the face x = hi must be inside"
    assert not np.any(ins[(X == -0.5) & mid]), "the face x = lo must be outside"
    assert np.all(ins[(Y == 0.75) & between(X, -0.5, 1.5) & mid]), "the face y = hi must be inside"
    assert not np.any(ins[(Y == -1.25) & mid]), "the face y = lo must be outside"
    want = (X > -0.5) & (X <= 1.5) & (Y > -1.25) & (Y <= 0.75) & (Z >= -0.25) & (Z < 1.75)
    assert np.array_equal(ins, want)


def test_non_convex_mesh_matches_ray_casting_and_placement_moves_with_the_mesh():
    """A torus (the inside test against trimesh's own ray tests) placed rotated and moved: each
    atom's centre is the rotated, moved cell centre, so the atoms follow the mesh."""
    atom = tc.atoms.cube(mesh=0.005)
    m = trimesh.creation.torus(0.06, 0.025, major_sections=24, minor_sections=12)
    vox = M.voxelize(m, atom)
    grid = lattice_points(m, atom)
    ref = m.contains(grid)
    assert vox.count == ref.sum() > 50
    assert np.all(m.contains(vox.centres))
    R = tc.builder.rotation_matrix((0.3, -0.2, 1.1))
    b = tc.SceneBuilder()
    ids = b.add_mesh(m, atom, position=(1.0, 2.0, 0.5), rotation=(0.3, -0.2, 1.1))
    centres = b.positions().reshape(len(ids), 8, 3).mean(axis=1)
    assert np.allclose(centres, vox.centres @ R.T + (1.0, 2.0, 0.5), atol=1e-12)
    moved = m.copy()
    moved.apply_transform(np.block([[R, np.array([[1.0], [2.0], [0.5]])], [np.zeros((1, 3)), np.ones((1, 1))]]))
    assert np.all(moved.contains(centres))


def test_shell_is_the_inside_within_thickness_of_the_surface():
    atom = tc.atoms.cube(mesh=0.005)  # pitch 0.01 m
    R, t = 0.08, 0.025
    m = M.sphere(radius=R, subdivisions=4)
    sag = R - np.min(np.abs(np.einsum("ij,ij->i", m.face_normals, m.triangles[:, 0])))  # facets' depth
    shell = M.voxelize(m, atom, fill="shell", thickness=t)
    solid = M.voxelize(m, atom)
    depth = R - np.linalg.norm(shell.centres, axis=1)  # distance to the round sphere
    assert np.all(halfspace_inside(m, shell.centres))
    assert depth.max() <= t + 1e-12 and depth.min() >= -1e-12
    all_depth = R - np.linalg.norm(solid.centres, axis=1)
    must = (all_depth < t - sag)  # surely within t of the facets
    got = {tuple(c) for c in np.round(shell.centres, 9)}
    assert all(tuple(c) in got for c in np.round(solid.centres[must], 9))
    assert shell.count < solid.count  # hollow: the deep cells are left out
    assert (all_depth > t).sum() == solid.count - shell.count


def test_open_vase_is_a_wall_of_thickness_around_its_surface():
    atom = tc.atoms.cube(mesh=0.0075)
    v = M.vase()
    assert not v.is_watertight
    t = 0.03
    vox = M.voxelize(v, atom, fill="shell", thickness=t)
    # distances to a dense sampling of the surface bound the true distance from above
    from scipy.spatial import cKDTree
    samples = trimesh.sample.sample_surface_even(v, 60_000, seed=1)[0]
    gap = cKDTree(samples).query(samples[:2000], k=2)[0][:, 1].max()
    d = cKDTree(samples).query(vox.centres)[0]
    assert d.max() <= t / 2 + gap
    assert vox.count > 100
    # the mouth is open: no atom in the middle of the lip's disc
    top = vox.centres[vox.centres[:, 2] > 0.2]
    assert len(top) and np.linalg.norm(top[:, :2], axis=1).min() > 0.03


def test_mesh_files_are_read_and_python_errors_say_what_to_do(tmp_path):
    atom = tc.atoms.cube(mesh=0.01)
    ball = M.sphere(radius=0.06, subdivisions=2)
    counts = set()
    for ext in ("obj", "stl", "ply", "glb"):
        p = tmp_path / f"ball.{ext}"
        ball.export(p)
        counts.add(M.voxelize(str(p), atom).count)
    assert len(counts) == 1
    with pytest.raises(M.MeshError, match="not watertight.*fill 'shell'"):
        M.voxelize(M.vase(), atom)
    with pytest.raises(M.MeshError, match="gives no atom"):
        M.voxelize(trimesh.creation.torus(0.037, 0.003), atom)
    with pytest.raises(M.MeshError, match="no such mesh file"):
        M.voxelize(tmp_path / "none.obj", atom)
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 not a mesh")
    with pytest.raises(M.MeshError, match="junk.stl"):
        M.voxelize(tmp_path / "junk.stl", atom)
    with pytest.raises(M.MeshError, match="needs a thickness"):
        M.voxelize(ball, atom, fill="shell")
    with pytest.raises(M.MeshError, match="does not tile space"):
        tc.SceneBuilder().add_mesh(ball, tc.atoms.hex_triple())
    # a shell far over the cap is refused from a lower bound, before its exact distances
    with pytest.raises(M.MeshError, match="fills at least .* more than the 1000 allowed"):
        M.voxelize(M.vase(), tc.atoms.cube(mesh=0.003), fill="shell", thickness=0.02, max_atoms=1000)
    assert M.voxelize(M.vase(), atom, fill="shell", thickness=0.02, max_atoms=1000).count <= 1000


CFG = """scene:
  meshes:
    - {MESH}
      position: [0, 0, 0.2]
cement: {{stiffness: 1000}}
simulation: {{dt: 1.0e-4, duration: 0.01}}
"""


@pytest.mark.parametrize("mesh,key,needle", [
    ("shape: vase", "scene.meshes[0].fill", "not watertight"),
    ("file: junk.stl", "scene.meshes[0].file", "junk.stl"),
    ("file: nothing.obj", "scene.meshes[0].file", "nothing.obj: no such mesh file"),
    ("{shape: {type: sphere, radius: 0.002}, fill: shell, thickness: 0.0001}", "scene.meshes[0].scale", "gives no atom"),
    ("shape: {type: box, extents: [0.5, 0.5, 0.5]}", "scene.meshes[0]", "fills 15625 cube atoms"),
    ("shape: {type: box}\n      atom: {type: hex_triple}", "scene.meshes[0].atom", "does not tile space"),
    ("shape: {type: cone}", "scene.meshes[0].shape", "vase, sphere or box"),
])
def test_bad_meshes_in_a_config_are_one_line_naming_key_and_file(tmp_path, capsys, mesh, key, needle):
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 not a mesh")
    if mesh.startswith("{"):
        text = CFG.replace("- {MESH}\n      position: [0, 0, 0.2]", "- " + mesh[:-1] + ", position: [0, 0, 0.2]}")
    else:
        text = CFG.replace("{MESH}", mesh)
    cfgp = tmp_path / "bad.yaml"
    cfgp.write_text(text.replace("{{", "{").replace("}}", "}"))
    for cmd in (["validate", str(cfgp)], ["run", str(cfgp), "--out", str(tmp_path / "out"), "--no-video"]):
        assert main(cmd) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "Traceback" not in err[0], err
        assert f"{cfgp}:" in err[0] and f" {key}: " in err[0] and needle in err[0], err[0]
    assert not (tmp_path / "out" / "summary.json").exists()


def test_config_mesh_file_is_relative_to_the_config(tmp_path, monkeypatch):
    (tmp_path / "sub").mkdir()
    M.sphere(radius=0.05, subdivisions=2).export(tmp_path / "sub" / "ball.obj")
    cfgp = tmp_path / "sub" / "c.yaml"
    cfgp.write_text("scene:\n  meshes:\n    - {file: ball.obj, density: 1000}\n")
    monkeypatch.chdir(tmp_path)
    from tcement import scenes as S
    b, info = S.populate(tc.load_config(cfgp))
    assert len(info.groups["mesh0"]) == M.voxelize(tmp_path / "sub" / "ball.obj", tc.atoms.cube()).count > 0


# --------------------------------------------------------------------------- the vases
VASES = {"vase_drop": ROOT / "configs" / "vase_drop.yaml", "vase_survives": ROOT / "configs" / "vase_survives.yaml"}
#: the run is cut here (s): the vase lands at ~0.31 s, and its pieces have come apart by then
SHORT = 0.42
_cache: dict = {}


def vase_outcome(name, halve, tmp_path_factory):
    from tcement.run import run

    key = (name, halve)
    if key not in _cache:
        cfg0 = tc.load_config(VASES[name])
        over = [f"simulation.duration={SHORT}", "output.plots=false"]
        if halve:
            over.append(f"simulation.dt={cfg0.simulation.dt / 2!r}")
        cfg = tc.load_config(VASES[name], over)
        out = tmp_path_factory.mktemp(f"{name}_{'half' if halve else 'dt'}")
        summary = run(cfg, out_dir=out, render=False, progress=False, log=lambda m: None)
        rows = list(csv.DictReader(open(out / "metrics.csv")))
        _cache[key] = (summary, rows)
    return _cache[key]


def falls_whole_then_lands(rows):
    """One piece and off the ground while it falls (t < 0.28 s), then on the ground."""
    fall = [r for r in rows if float(r["t"]) < 0.28]
    assert fall and all(int(r["fragments"]) == 1 and int(r["grounded_fragments"]) == 0 for r in fall)
    assert any(int(r["grounded_fragments"]) > 0 for r in rows if float(r["t"]) >= 0.28)


@pytest.mark.parametrize("halve", [False, True], ids=["dt", "dt/2"])
def test_vase_dropped_from_half_a_metre_shatters(halve, tmp_path_factory):
    s, rows = vase_outcome("vase_drop", halve, tmp_path_factory)
    falls_whole_then_lands(rows)
    assert s["t_first_break"] is not None and s["t_first_break"] > 0.28
    assert s["fragments_final"] > 5, s["fragments_final"]


@pytest.mark.parametrize("halve", [False, True], ids=["dt", "dt/2"])
def test_vase_with_stronger_cement_survives_the_same_drop(halve, tmp_path_factory):
    s, rows = vase_outcome("vase_survives", halve, tmp_path_factory)
    falls_whole_then_lands(rows)
    assert all(int(r["fragments"]) == 1 for r in rows), [r["fragments"] for r in rows]
    assert s["fragments_final"] == 1


def test_meshes_together_over_the_scene_cap_are_refused_on_the_one_that_overflows(tmp_path, capsys):
    cfgp = tmp_path / "two.yaml"
    cfgp.write_text("scene:\n  meshes:\n"
                    "    - {shape: {type: box, extents: [0.36, 0.36, 0.36]}}\n"
                    "    - {shape: {type: box, extents: [0.36, 0.36, 0.36]}, position: [1, 0, 0]}\n")
    assert main(["validate", str(cfgp)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{cfgp}:4: scene.meshes[1]: " in err[0] and "11664 atoms, more than the 10000" in err[0], err
