"""``tcement export`` / :mod:`tcement.export`: each format read back by an independent reader (pxr
for USD, vtk's XML reader and an XML parse of the .pvd for VTK, ase for extended XYZ) against
trajectory.h5, and the bad inputs (one line, exit 2, nothing half-written)."""

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
MEDIUM = ROOT / "configs" / "column_breaks_in_three.yaml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """The medium column for 0.5 s (14 frames, cement breaking at frames 8-9) with a trajectory."""
    from tcement.config import load_config
    from tcement.run import run

    out = tmp_path_factory.mktemp("export") / "run"
    cfg = load_config(MEDIUM, ["simulation.duration=0.5", "output.plots=false", "output.trajectory=true"])
    run(cfg, out_dir=out, render=False, progress=False, log=lambda m: None)
    return out


@pytest.fixture(scope="module")
def traj(run_dir):
    with h5py.File(run_dir / "trajectory.h5", "r") as f:
        d = {k: f[k][...] for k in ("frames/positions", "frames/velocities", "frames/fragment", "frames/time",
                                    "frames/step", "masses/atom", "masses/hidden", "masses/mass", "atoms/id",
                                    "links/pairs", "links/type", "links/break_step")}
        d["fps"] = float(f.attrs["fps"])
        d["bob"] = int(f["environment"].attrs["pendulum_bob"])
        d["pivot"] = int(f["environment"].attrs["pendulum_pivot"])
    d["hidden"] = d["masses/hidden"].astype(bool)
    return d


def cli(*args):
    """``tcement`` in-process: (exit code, stdout, stderr) through capsys-free redirection."""
    import contextlib
    import io

    from tcement.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in args])
    return rc, out.getvalue(), err.getvalue()


def one_line_error(rc, out, err):
    assert rc == 2, (rc, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("tcement: error: ") and "Traceback" not in err, err
    return lines[0]


# ---------------------------------------------------------------------------------------- USD
def test_usd_time_samples_and_points_equal_the_trajectory(run_dir, traj):
    from pxr import Usd, UsdGeom

    rc, out, err = cli("export", run_dir, "--to", "usd")
    assert rc == 0, err
    path = run_dir / "export" / "column_breaks_in_three.usd"
    assert out.strip() == f"usd: {path}"
    stage = Usd.Stage.Open(str(path))
    n = traj["frames/time"].shape[0]
    assert stage.GetTimeCodesPerSecond() == traj["fps"] == stage.GetFramesPerSecond()
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, n - 1)
    x = traj["frames/positions"]
    atoms = [p for p in stage.Traverse() if p.GetTypeName() == "Mesh" and p.GetName().startswith("atom_")]
    assert len(atoms) == 7  # the column's blocks (the hidden ceiling copy is not drawn)
    for prim in atoms:
        a = int(prim.GetName()[5:])
        ms = np.nonzero((traj["masses/atom"] == a) & ~traj["hidden"])[0]
        pts = UsdGeom.Mesh(prim).GetPointsAttr()
        assert pts.GetTimeSamples() == list(range(n))
        for k in (0, 6, n - 1):
            assert np.array_equal(np.array(pts.Get(k), dtype=np.float32), x[k][ms]), (a, k)
        idx = np.array(UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get())
        assert len(idx) >= 3 * 8 and idx.min() >= 0 and idx.max() < len(ms)
        frag = UsdGeom.PrimvarsAPI(prim).GetPrimvar("fragment")
        col = int(np.searchsorted(traj["atoms/id"], a))
        assert [frag.Get(k) for k in range(n)] == traj["frames/fragment"][:, col].tolist()
    # cement: one curve group per break frame, invisible from that frame on
    bs, step = traj["links/break_step"], traj["frames/step"]
    groups = [p for p in stage.Traverse() if p.GetTypeName() == "BasisCurves" and p.GetParent().GetName() == "Cement"]
    broken = [p for p in groups if p.GetName().startswith("broken_at_")]
    assert broken and any(p.GetName() == "intact" for p in groups)
    total = 0
    for p in broken:
        g = int(p.GetName()[len("broken_at_"):])
        vis = UsdGeom.Imageable(p).GetVisibilityAttr()
        assert vis.Get(g - 1) == UsdGeom.Tokens.inherited and vis.Get(g) == vis.Get(n - 1) == UsdGeom.Tokens.invisible
        links = np.nonzero((bs >= 0) & (bs <= step[g]) & (bs > step[g - 1]))[0]
        links = links[~traj["hidden"][traj["links/pairs"][links]].any(axis=1)]
        cv = UsdGeom.BasisCurves(p)
        assert len(cv.GetCurveVertexCountsAttr().Get()) == len(links)
        assert np.array_equal(np.array(cv.GetPointsAttr().Get(0), np.float32), x[0][traj["links/pairs"][links]
                                                                                     .reshape(-1)])
        total += len(links)
    assert total > 10
    # the pendulum and the ground
    bob = UsdGeom.Sphere(stage.GetPrimAtPath("/World/Pendulum/bob"))
    op = bob.GetOrderedXformOps()[0]
    assert np.allclose(np.array(op.Get(5)), x[5][traj["bob"]], atol=1e-6)
    assert stage.GetPrimAtPath("/World/Ground").IsValid()


def test_usd_points_option_and_a_frame_range(run_dir, traj, tmp_path):
    from pxr import Usd, UsdGeom

    out = tmp_path / "pts.usda"
    rc, _, err = cli("export", run_dir, "--to", "usd", "--points", "--frames", "2:12:3", "--out", out)
    assert rc == 0, err
    stage = Usd.Stage.Open(str(out))
    pts = UsdGeom.Points(stage.GetPrimAtPath("/World/Atoms/masses"))
    attr = pts.GetPointsAttr()
    assert attr.GetTimeSamples() == [2, 5, 8, 11]
    ids = np.array(UsdGeom.PrimvarsAPI(pts).GetPrimvar("mass_id").Get())
    show = np.nonzero(~traj["hidden"])[0]
    assert sorted(ids.tolist()) == sorted(set(show.tolist()) - {traj["bob"], traj["pivot"]})
    assert np.array_equal(np.array(attr.Get(8), np.float32), traj["frames/positions"][8][ids])
    assert len(pts.GetWidthsAttr().Get()) == len(ids)
    assert not [p for p in stage.Traverse() if p.GetName().startswith("atom_")]


def expected_colours(atom_ids, frag):
    """(A, 3) the documented colour of each atom at a frame: the palette entry of the lowest atom
    id of its fragment (supports grey), computed here from frames/fragment alone."""
    from tcement.render.colors import FIXED_COLOR, PALETTE

    out = np.tile(FIXED_COLOR, (len(frag), 1))
    for f in set(frag[frag >= 0].tolist()):
        out[frag == f] = PALETTE[int(atom_ids[frag == f].min()) % len(PALETTE)]
    return out


def late_frame(traj):
    """The last frame, where the column is in pieces whose lowest atom ids are not their
    fragment numbers (so a colour by fragment number, or by another atom, would differ)."""
    k = traj["frames/time"].shape[0] - 1
    frag, ids = traj["frames/fragment"][k], traj["atoms/id"]
    pieces = sorted(set(frag[frag >= 0].tolist()))
    assert len(pieces) >= 3
    lowest = [int(ids[frag == f].min()) for f in pieces]
    highest = [int(ids[frag == f].max()) for f in pieces]
    assert lowest != pieces and lowest != highest
    return k


def test_usd_mesh_colours_and_fragments_at_a_late_frame_follow_the_trajectory(run_dir, traj, tmp_path):
    """Each atom's primvars:fragment is its column of frames/fragment, and its displayColor the
    palette colour of its fragment's lowest atom id (as the renderer's fragment colouring)."""
    from pxr import Usd, UsdGeom

    k = late_frame(traj)
    out = tmp_path / "late.usda"
    rc, _, err = cli("export", run_dir, "--to", "usd", "--frames", f"{k - 1}:", "--out", out)
    assert rc == 0, err
    stage = Usd.Stage.Open(str(out))
    ids, frag = traj["atoms/id"], traj["frames/fragment"][k]
    want = expected_colours(ids, frag)
    atoms = [p for p in stage.Traverse() if p.GetTypeName() == "Mesh" and p.GetName().startswith("atom_")]
    assert len(atoms) == 7
    for prim in atoms:
        c = int(np.searchsorted(ids, int(prim.GetName()[5:])))
        pv = UsdGeom.PrimvarsAPI(prim)
        assert pv.GetPrimvar("fragment").Get(k) == frag[c]
        got = np.array(pv.GetPrimvar("displayColor").Get(k), dtype=np.float64)
        assert got.shape == (1, 3) and np.allclose(got[0], want[c], atol=1e-6), (prim.GetName(), got, want[c])


def test_usd_points_fragment_and_colour_of_each_mass_at_a_late_frame(run_dir, traj, tmp_path):
    """--points: each mass's fragment primvar is its atom's frames/fragment entry at the frame,
    and its vertex colour that fragment's colour (lowest atom id)."""
    from pxr import Usd, UsdGeom

    k = late_frame(traj)
    out = tmp_path / "late_points.usda"
    rc, _, err = cli("export", run_dir, "--to", "usd", "--points", "--frames", f"{k - 1}:", "--out", out)
    assert rc == 0, err
    stage = Usd.Stage.Open(str(out))
    pts = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/Atoms/masses"))
    mass_id = np.array(pts.GetPrimvar("mass_id").Get())
    ids, frag = traj["atoms/id"], traj["frames/fragment"][k]
    col = np.searchsorted(ids, traj["masses/atom"][mass_id])
    assert np.array_equal(np.array(pts.GetPrimvar("fragment").Get(k)), frag[col])
    assert len(set(frag[col].tolist())) >= 3
    got = np.array(pts.GetPrimvar("displayColor").Get(k), dtype=np.float64)
    assert got.shape == (len(mass_id), 3) and np.allclose(got, expected_colours(ids, frag)[col], atol=1e-6)


# ---------------------------------------------------------------------------------------- VTK
def test_vtk_series_and_pvd_read_back(run_dir, traj, tmp_path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    out = tmp_path / "series"
    rc, _, err = cli("export", run_dir, "--to", "vtk", "--out", out, "--frames", "::2")
    assert rc == 0, err
    frames = list(range(0, traj["frames/time"].shape[0], 2))
    root = ET.parse(out / "column_breaks_in_three.pvd").getroot()
    assert root.get("type") == "Collection"
    ds = root.find("Collection").findall("DataSet")
    assert [float(d.get("timestep")) for d in ds] == pytest.approx(traj["frames/time"][frames].tolist(), abs=1e-9)
    assert sorted(p.name for p in out.iterdir()) == sorted([d.get("file") for d in ds] +
                                                          ["column_breaks_in_three.pvd"])
    show = np.nonzero(~traj["hidden"])[0]
    pairs, bs = traj["links/pairs"], traj["links/break_step"]
    vis = ~traj["hidden"][pairs].any(axis=1)
    for d, k in zip(ds, frames):
        r = vtkXMLPolyDataReader()
        r.SetFileName(str(out / d.get("file")))
        r.Update()
        pd = r.GetOutput()
        assert np.array_equal(vtk_to_numpy(pd.GetPoints().GetData()), traj["frames/positions"][k][show])
        mid = vtk_to_numpy(pd.GetPointData().GetArray("mass_id"))
        assert np.array_equal(mid, show)
        sp = vtk_to_numpy(pd.GetPointData().GetArray("speed"))
        v = traj["frames/velocities"][k][show].astype(np.float64)
        assert np.allclose(sp, np.linalg.norm(v, axis=1), rtol=1e-6, atol=1e-9)
        col = np.searchsorted(traj["atoms/id"], traj["masses/atom"][show])
        assert np.array_equal(vtk_to_numpy(pd.GetPointData().GetArray("fragment")), traj["frames/fragment"][k][col])
        intact = vis & ((bs < 0) | (bs > traj["frames/step"][k]))
        lines = vtk_to_numpy(pd.GetLines().GetConnectivityArray()).reshape(-1, 2)
        assert np.array_equal(show[lines], pairs[intact])
        lt = vtk_to_numpy(pd.GetCellData().GetArray("link_type"))
        zone = vtk_to_numpy(pd.GetCellData().GetArray("cement_zone"))
        assert np.array_equal(lt, traj["links/type"][intact])
        assert set(np.unique(zone[lt == 3])) <= {1, 2, 3} and np.all(zone[lt != 3] == 0)
    assert len(ds) == 7


# ---------------------------------------------------------------------------------------- XYZ
def test_extended_xyz_reads_back_in_ase(run_dir, traj):
    import ase.io

    rc, _, err = cli("export", run_dir, "--to", "xyz", "--frames", "3:")
    assert rc == 0, err
    frames = ase.io.read(run_dir / "export" / "column_breaks_in_three.xyz", index=":")
    n = traj["frames/time"].shape[0]
    assert len(frames) == n - 3
    show = np.nonzero(~traj["hidden"])[0]
    col = np.searchsorted(traj["atoms/id"], traj["masses/atom"][show])
    for k, at in zip(range(3, n), frames):
        assert at.info["frame"] == k and at.info["step"] == traj["frames/step"][k]
        assert at.info["Time"] == pytest.approx(traj["frames/time"][k], abs=1e-9)
        assert np.array_equal(at.positions.astype(np.float32), traj["frames/positions"][k][show])
        assert np.array_equal(at.arrays["velo"].astype(np.float32), traj["frames/velocities"][k][show])
        assert np.array_equal(at.arrays["fragment"], traj["frames/fragment"][k][col])
        assert np.array_equal(at.arrays["atom"], traj["masses/atom"][show])
        assert np.allclose(at.arrays["mass"], traj["masses/mass"][show], rtol=1e-8)
    species = (run_dir / "export" / "column_breaks_in_three.xyz").read_text().splitlines()[2].split()[0]
    assert species == "hex_triple"


# ---------------------------------------------------------------------------------------- bad input
def test_bad_inputs_are_one_line_exit_2_and_write_nothing(run_dir, tmp_path):
    # a run folder without a trajectory
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "summary.json").write_text("{}")
    line = one_line_error(*cli("export", bare, "--to", "xyz"))
    assert "no trajectory.h5" in line and "--trajectory" in line
    assert sorted(p.name for p in bare.iterdir()) == ["summary.json"]
    assert "no such run folder" in one_line_error(*cli("export", tmp_path / "nothing", "--to", "xyz"))
    # frame ranges outside the trajectory (14 frames: 0..13) or malformed
    for spec, needle in (("0:99", "ends after"), ("20:", "starts after"), ("::0", "step"), ("a:b", "A:B:S"),
                         ("5:5", "no frame")):
        line = one_line_error(*cli("export", run_dir, "--to", "xyz", "--frames", spec, "--out", tmp_path / "f.xyz"))
        assert needle in line, (spec, line)
        assert not (tmp_path / "f.xyz").exists()
    # unknown format (argparse) and the library function
    line = one_line_error(*cli("export", run_dir, "--to", "stl"))
    assert "invalid choice" in line and "usd" in line and "obj" in line
    from tcement.export import ExportError, export

    with pytest.raises(ExportError, match="unknown format"):
        export(run_dir, "stl")
    # an existing output is kept without --force, replaced with it
    dest = tmp_path / "keep.xyz"
    dest.write_text("mine")
    line = one_line_error(*cli("export", run_dir, "--to", "xyz", "--out", dest))
    assert "exists" in line and "--force" in line and dest.read_text() == "mine"
    folder = tmp_path / "keep_vtk"
    folder.mkdir()
    (folder / "x.vtp").write_text("mine")
    one_line_error(*cli("export", run_dir, "--to", "vtk", "--out", folder))
    assert (folder / "x.vtp").read_text() == "mine"
    rc, _, err = cli("export", run_dir, "--to", "xyz", "--out", dest, "--force", "--frames", "0")
    assert rc == 0, err
    assert dest.read_text().startswith("366\nProperties=")
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no temporary left


def test_a_failing_writer_leaves_no_output(run_dir, tmp_path, monkeypatch):
    from tcement.export import export, xyz

    def boom(traj, frames, path):
        Path(path).write_text("half")
        raise OSError("disk full")

    monkeypatch.setattr(xyz, "write_xyz", boom)
    with pytest.raises(OSError, match="disk full"):
        export(run_dir, "xyz", out=tmp_path / "out.xyz")
    assert list(tmp_path.iterdir()) == []


def test_missing_extra_is_named_in_one_line(run_dir, tmp_path, monkeypatch):
    """With pxr and vtkmodules unimportable, usd and vtk name the 'export' extra; xyz still works."""
    for mod in ("pxr", "vtkmodules"):
        monkeypatch.setitem(sys.modules, mod, None)  # import raises ImportError
    for fmt in ("usd", "vtk"):
        line = one_line_error(*cli("export", run_dir, "--to", fmt, "--out", tmp_path / f"o_{fmt}"))
        assert "'export'" in line and "pip install" in line
        assert not (tmp_path / f"o_{fmt}").exists()
    rc, _, err = cli("export", run_dir, "--to", "xyz", "--out", tmp_path / "o.xyz", "--frames", "0:2")
    assert rc == 0, err


def test_a_file_without_a_later_frame_dataset_opens_and_one_without_a_required_one_is_refused(run_dir, tmp_path):
    """The reader follows tcement.trajectory_format: a file of earlier tcement lacking a dataset of
    LATER_FRAME_DATASETS opens (its frames read it as zeros); a file lacking any other frame
    dataset is refused with an ExportError naming it, not read short."""
    import shutil

    from tcement.export import ExportError, open_trajectory
    from tcement.trajectory_format import FRAME_DATASETS, LATER_FRAME_DATASETS, REQUIRED_FRAME_DATASETS

    assert LATER_FRAME_DATASETS and set(REQUIRED_FRAME_DATASETS) == set(FRAME_DATASETS) - set(LATER_FRAME_DATASETS)
    for name in FRAME_DATASETS:
        path = tmp_path / f"without_{name}.h5"
        shutil.copyfile(run_dir / "trajectory.h5", path)
        with h5py.File(path, "r+") as f:
            del f["frames"][name]
        if name in LATER_FRAME_DATASETS:
            with open_trajectory(path) as t:
                assert t.n_frames == 14 and not np.any(t.frame(3)[name])
        else:
            with pytest.raises(ExportError, match=name):
                open_trajectory(path)
