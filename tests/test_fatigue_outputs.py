"""Fatigue in a run's outputs: breaks.csv's cause, metrics.csv's max_damage and mean_damage,
state_final.npz, trajectory.h5 and the VTK export's cell data ``damage``, and the render colour
mode "damage"."""

import csv
import json
import textwrap

import h5py
import numpy as np
import pytest

import tcement as tc

#: Two cubes one mesh apart, cemented by their four facing corners; the lower one fastened by its
#: bottom on a shaking table. The upper one rocks, its four links wear out by fatigue (two at
#: 0.080 s, two at 0.092 s) and it comes off: two fragments from the frame at 0.1 s.
TINY = """
scene:
  blocks:
    - atom: {type: cube, mesh: 0.01, mass: 0.01, stiffness: 5000, damping: 0.1}
      position: [0.0, 0.0, 0.0]
    - atom: {type: cube, mesh: 0.01, mass: 0.01, stiffness: 5000, damping: 0.1}
      position: [0.0, 0.0, 0.02]
cement: {stiffness: 1000, damping: 0.02, peak_ratio: 1.05, break_ratio: 1.1, free_ratio: 1.2,
         contact_distance: 0.0105, fatigue: {exponent: 1.5, endurance: 0.05}}
environment:
  ground: {stiffness: 20000, damping: 5, radius: 0.0}
  foundations: {groups: [block0], anchor: bottom}
  shaker: {amplitude: [0.002, 0, 0], frequency: 15, ramp: 0.02}
  collisions: {stiffness: 5000, damping: 0.1}
simulation: {dt: 1.0e-4, duration: 0.16}
output: {fps: 100, trajectory: true, plots: false}
"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from tcement.run import run

    d = tmp_path_factory.mktemp("fatigue")
    (d / "tiny.yaml").write_text(textwrap.dedent(TINY))
    out = d / "run"
    run(tc.load_config(d / "tiny.yaml"), out_dir=out, render=False, progress=False, log=lambda m: None)
    return out


def test_breaks_metrics_and_final_state_record_the_damage(run_dir):
    breaks = list(csv.DictReader(open(run_dir / "breaks.csv")))
    assert len(breaks) == 4 and {b["cause"] for b in breaks} == {"fatigue"}
    rows = list(csv.DictReader(open(run_dir / "metrics.csv")))
    mx = np.array([float(r["max_damage"]) for r in rows])
    mean = np.array([float(r["mean_damage"]) for r in rows])
    assert mx[0] < 1.0 and mx[-1] == 1.0 and mean[-1] == 1.0
    assert np.all(np.diff(mean) >= 0) and np.all(mean <= mx)  # damage only grows
    assert np.any((mean > 0.0) & (mean < 1.0))  # a frame where the joint is worn but holds
    summary = json.load(open(run_dir / "summary.json"))
    apart = [float(r["t"]) for r in rows if int(r["fragments"]) > 1]
    assert apart and summary["t_collapse"] == pytest.approx(apart[0])  # the first frame in two pieces
    assert int(rows[0]["fragments"]) == 1 and summary["t_collapse"] >= max(float(b["t"]) for b in breaks)
    assert summary["max_damage_final"] == 1.0 and summary["mean_damage_final"] == 1.0
    final = np.load(run_dir / "state_final.npz")
    cem = np.nonzero(np.array(final["damage"]) > 0)[0]
    assert len(cem) == 4 and np.all(final["damage"][cem] == 1.0)
    assert final["link_damage"].shape[0] == 2  # the two buffers of the counter, for --resume


def test_trajectory_and_vtk_carry_the_damage_of_each_frame(run_dir, tmp_path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    from tcement.export import open_trajectory
    from tcement.export.vtk import write_vtk

    with h5py.File(run_dir / "trajectory.h5", "r") as f:
        dmg = f["frames/damage"][...]
        pairs = f["links/pairs"][...]
        break_step = f["links/break_step"][...]
        step = f["frames/step"][...]
    rows = list(csv.DictReader(open(run_dir / "metrics.csv")))
    cem = dmg[-1] > 0
    assert np.allclose(dmg.max(axis=1), [float(r["max_damage"]) for r in rows])
    assert np.allclose(dmg[:, cem].mean(axis=1), [float(r["mean_damage"]) for r in rows])  # over the cement
    with open_trajectory(run_dir) as traj:
        write_vtk(traj, range(traj.n_frames), tmp_path)
    worn = [k for k in range(len(step)) if 0 < dmg[k].max() < 1]
    cracked = [k for k in range(len(step)) if 0 < ((break_step >= 0) & (break_step <= step[k])).sum() < 4]
    assert worn and cracked  # worn and whole; two links broken, two still holding
    for k in (0, worn[0], cracked[0], len(step) - 1):
        r = vtkXMLPolyDataReader()
        r.SetFileName(str(tmp_path / f"{traj.name}_{k:05d}.vtp"))
        r.Update()
        pd = r.GetOutput()
        cell = vtk_to_numpy(pd.GetCellData().GetArray("damage"))
        intact = np.nonzero((break_step < 0) | (break_step > step[k]))[0]
        assert len(cell) == len(intact)
        np.testing.assert_array_equal(cell, dmg[k][intact])
    assert len(pairs) == dmg.shape[1] and cem.sum() == 4


def test_the_damage_colour_mode_greys_sound_cement_and_reddens_worn_cement():
    from tcement.render import colors as C
    from tcement.render.drawing import COLOR_MODES

    assert "damage" in COLOR_MODES
    c = C.damage_colors([0.0, 0.5, 1.0])
    assert np.allclose(c[0], C.NEUTRAL_COLOR) and np.allclose(c[2], C.DAMAGE_SCALE[-1])
    assert c[2][0] > c[2][1] and c[2][0] > c[2][2]  # red
