"""``tcement export RUN --to obj [--frame T]``: the fragments of one frame as an OBJ + MTL, read
back by trimesh with one body per fragment."""

import numpy as np
import pytest

import tcement as tc
from tcement.cli import main
from tcement.export import ExportError, export, open_trajectory
from tcement.render.colors import PALETTE

trimesh = pytest.importorskip("trimesh")


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    """Two pairs of cemented cubes, 20 cm apart, resting on the ground: two fragments of two atoms
    (atoms 0-1 and 2-3), three frames in trajectory.h5."""
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=1e-4)
    cube = tc.atoms.cube(mesh=0.02, mass=0.01, stiffness=2000, damping=0.5, prestress=0.01)
    for x0 in (0.0, 0.2):
        b.add_atom(cube, position=(x0, 0.0, 0.0101))
        b.add_atom(cube, position=(x0 + 0.04, 0.0, 0.0101))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=5000.0, threshold=0.02, damping=0.2), radius=0.01)
    b.add_ground(height=0.0, stiffness=2.0e4, damping=2.0)
    b.cement(tc.Cement(stiffness=3000.0, damping=0.2), contact_distance=0.021)
    out = tmp_path_factory.mktemp("pairs") / "run"
    s = tc.run_scene(b, out=out, duration=0.07, fps=25, name="pairs", trajectory=True, render=False, plots=False)
    assert s["fragments_final"] == 2 and s["frames"] == 3
    return out


def test_obj_holds_one_body_per_fragment_with_its_colour(pairs):
    path = export(pairs, "obj")
    assert path == pairs / "export" / "pairs_00002.obj" and path.with_suffix(".mtl").is_file()
    scene = trimesh.load(path)
    assert isinstance(scene, trimesh.Scene) and sorted(scene.geometry) == ["fragment_0", "fragment_1"]
    with open_trajectory(pairs) as traj:
        x = traj.frame(2)["positions"].astype(np.float64)
        for name, atoms in (("fragment_0", (0, 1)), ("fragment_1", (2, 3))):
            g = scene.geometry[name]
            # the hulls of its two cubes: every mass a vertex, where it is at that frame, closed
            masses = np.nonzero(np.isin(traj.atom, atoms))[0]
            assert len(g.vertices) == len(masses) == 16 and len(g.faces) == 2 * 12
            assert np.allclose(np.sort(g.vertices, axis=0), np.sort(x[masses], axis=0), atol=1e-6)
            bodies = g.split(only_watertight=True)
            assert len(bodies) == 2 and all(bd.volume > 0 for bd in bodies)  # outward, closed
            want = np.round(PALETTE[min(atoms)] * 255)
            assert np.allclose(g.visual.material.main_color[:3], want, atol=1), name


def test_obj_frame_choice_and_refusals(pairs, tmp_path, capsys):
    out = tmp_path / "at.obj"
    assert main(["export", str(pairs), "--to", "obj", "--frame", "0.035", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"obj: {out}"
    assert ", frame 1, t = 0.0" in out.read_text().splitlines()[0]  # the nearest frame to 0.035 s
    assert "mtllib at.mtl" in out.read_text() and "newmtl fragment_1" in (tmp_path / "at.mtl").read_text()
    with pytest.raises(ExportError, match="exists; use --force"):
        export(pairs, "obj", out=out, frame=0.04)
    export(pairs, "obj", out=out, frame=0.0, force=True)
    assert ", frame 0, t = 0 s" in out.read_text().splitlines()[0]
    for kw, match in ((dict(frame=5.0), "holds 0 to 0.08 s"), (dict(frames="0:2"), "--frame T"),
                      (dict(out=tmp_path / "x.stl"), "ends in .obj")):
        with pytest.raises(ExportError, match=match):
            export(pairs, "obj", **kw)
    with pytest.raises(ExportError, match="option of --to obj"):
        export(pairs, "xyz", frame=0.04)
    assert main(["export", str(pairs), "--to", "obj", "--frame", "9"]) == 2
    assert "holds 0 to 0.08 s" in capsys.readouterr().err
