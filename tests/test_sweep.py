"""``tcement sweep`` / ``tcement.sweep(...)`` on a Dask LocalCluster, with a scene of two cemented
cubes dropped on the ground (a few hundred steps per cell)."""

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import tcement
from tcement.cli import main
from tcement.run import OUTPUT_NAMES

ROOT = Path(__file__).resolve().parents[1]
TINY = """# two cemented cubes, one on the other, resting on the ground
scene:
  blocks:
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.0, 0.0, 0.011]
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.0, 0.0, 0.032]
cement: {stiffness: 1000, peak_ratio: 1.05, break_ratio: 1.3, free_ratio: 1.35, contact_distance: 0.022}
environment:
  friction: {static: 0.6, kinetic: 0.5}
simulation: {dt: 2.0e-4, duration: 0.1}
output: {resolution: [64, 48], plots: false, fps: 50}
"""
NO_STILL = {"still": False}


def _plain(df):
    return df.astype(object).where(df.notna(), None)


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    env = {"OPENBLAS_NUM_THREADS": "1"}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", env=env,
                      silence_logs=50) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY)
    return p


def test_a_2x2_grid_runs_every_cell_then_a_rerun_skips_them(tiny, tmp_path, client):
    out = tmp_path / "sw"
    vary = {"cement.enabled": [True, False], "simulation.duration": [0.03, 0.05]}
    msgs = []
    df = tcement.sweep(tiny, vary=vary, client=client, out=out, log=msgs.append)
    assert list(df.columns[:3]) == ["cell", "cement.enabled", "simulation.duration"]
    for col in ("status", "outcome", "fragments_final", "fragments_max", "broken_links", "t_first_break", "steps",
                "wall_time_s", "worker"):
        assert col in df.columns
    assert len(df) == 4 and (df["status"] == "ok").all(), df[["status", "error"]]
    assert list(zip(df["cement.enabled"], df["simulation.duration"])) == [
        (True, 0.03), (True, 0.05), (False, 0.03), (False, 0.05)]
    # cemented, the two cubes are one fragment; without cement, two
    assert df["outcome"].tolist() == ["resists", "resists", "breaks_in_two", "breaks_in_two"]
    assert df["fragments_final"].tolist() == [1, 1, 2, 2]
    # time to collapse: never for the cemented pair; at the release (first frame) without cement
    assert df["t_collapse"].isna().tolist() == [True, True, False, False]
    assert df["t_collapse"].tolist()[2:] == [0.0, 0.0]
    assert (df["steps"].to_numpy() > 0).all()
    # the table is results.csv, and results.parquet holds the same rows
    pd.testing.assert_frame_equal(df, pd.read_csv(out / "results.csv"), check_dtype=False)
    pd.testing.assert_frame_equal(_plain(df), _plain(pd.read_parquet(out / "results.parquet")), check_dtype=False)
    for name in ("sweep.resolved.yaml", "phase.png", "contact_sheet.png", "collapse.png"):
        assert (out / name).stat().st_size > 0, name
    for cid in df["cell"]:
        files = {p.name for p in (out / "cells" / cid).iterdir()}
        assert set(OUTPUT_NAMES) - {"trajectory.h5"} <= files, files  # (trajectory.h5: output.trajectory)
        assert any(f.startswith("still_") for f in files), files
        assert not (out / "cells" / cid / "checkpoint").exists()
    stamp = {cid: (out / "cells" / cid / "summary.json").stat().st_mtime_ns for cid in df["cell"]}
    msgs.clear()
    df2 = tcement.sweep(tiny, vary=vary, client=client, out=out, log=msgs.append)
    assert "4 done before, 0 to run" in msgs[0]
    pd.testing.assert_frame_equal(df, df2)
    assert stamp == {cid: (out / "cells" / cid / "summary.json").stat().st_mtime_ns for cid in df["cell"]}


def test_a_failing_and_a_timed_out_cell_are_recorded_in_their_rows(tiny, tmp_path, client):
    out = tmp_path / "sw"
    # dt 0.004 s is over this scene's stability bound: the run refuses it when the scene is built
    vary = {"simulation.dt": [2e-4, 4e-3]}
    df = tcement.sweep(tiny, vary=vary, client=client, out=out, outputs=NO_STILL, set="simulation.duration=0.02",
                       log=lambda m: None)
    ok, failed = df.iloc[0], df.iloc[1]
    assert ok["status"] == "ok" and pd.isna(ok["error"]) and ok["outcome"] == "resists"
    assert failed["status"] == "failed" and pd.isna(failed["outcome"])
    assert "stability" in failed["error"] and "\n" not in failed["error"]
    assert pd.read_csv(out / "results.csv")["status"].tolist() == ["ok", "failed"]
    # a rerun leaves both alone; --retry-failed runs the failed one again
    msgs = []
    tcement.sweep(tiny, vary=vary, client=client, out=out, outputs=NO_STILL, set="simulation.duration=0.02",
                  retry_failed=True, log=msgs.append)
    assert "1 done before, 1 to run" in msgs[0]
    # 1000 s of simulated time runs past a 15 s cell time limit: stopped part of the way, recorded
    df = tcement.sweep(tiny, vary={"simulation.duration": [1000.0]}, client=client, out=tmp_path / "sw2",
                       outputs=NO_STILL, cell_timeout=15.0, log=lambda m: None)
    slow = df.iloc[0]
    assert slow["status"] == "timeout" and "time limit of 15 s" in slow["error"]
    if not pd.isna(slow["steps"]):  # (on a very busy machine the limit can come while the scene is built)
        assert 0 <= slow["steps"] < 5_000_000


def test_a_worker_killed_mid_cell_is_replaced_and_the_sweep_completes(tiny, tmp_path, client):
    out = tmp_path / "sw"
    box = {}

    def go():
        try:
            box["df"] = tcement.sweep(tiny, vary={"cement.peak_ratio": [1.002, 1.08]}, client=client, out=out,
                                      set=["simulation.duration=6.0"], outputs=NO_STILL, log=lambda m: None)
        except BaseException as e:  # noqa: BLE001
            box["err"] = e

    t = threading.Thread(target=go)
    t.start()
    victim = None
    deadline = time.time() + 120
    while victim is None and time.time() < deadline:
        busy = {w: ks for w, ks in client.processing().items() if any("tcement-cell" in str(k) for k in ks)}
        if busy:
            victim = sorted(busy)[0]
        time.sleep(0.2)
    assert victim is not None, "no cell started"
    time.sleep(0.3)  # in the middle of the cell (a warm cell of 3 s simulated ended within a 1 s wait)
    busy = {w for w, ks in client.processing().items() if any("tcement-cell" in str(k) for k in ks)}
    assert victim in busy, "the cell ended before the worker could be killed: make it longer"
    pid = client.run(os.getpid, workers=[victim])[victim]
    os.kill(pid, signal.SIGKILL)
    t.join(300)
    assert not t.is_alive() and "err" not in box, box.get("err")
    df = box["df"]
    assert (df["status"] == "ok").all(), df[["status", "error"]]
    assert victim not in set(df["worker"])  # the killed worker's cell ran again on another one
    # the killed cell's scratch folder was removed by the cell that ran after it
    assert not list(Path(tempfile.gettempdir()).glob(f"tcement-cell-{pid}-*"))


def test_a_cell_is_bit_identical_to_tcement_run_with_the_same_set_values(tiny, tmp_path, client):
    out = tmp_path / "sw"
    df = tcement.sweep(tiny, vary={"cement.stiffness": [900], "environment.friction.kinetic": [0.3]},
                       client=client, out=out, outputs=NO_STILL, log=lambda m: None)
    assert df["status"].tolist() == ["ok"]
    run_out = tmp_path / "run"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "tcement.cli", "run", str(tiny), "--set", "cement.stiffness=900",
                        "--set", "environment.friction.kinetic=0.3", "--set", "simulation.threads=1", "--no-video",
                        "--quiet", "--out", str(run_out)], capture_output=True, text=True, cwd=ROOT, env=env,
                       timeout=240)
    assert p.returncode == 0, p.stderr
    with np.load(out / "cells" / df["cell"][0] / "state_final.npz") as a, np.load(run_out / "state_final.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            assert np.array_equal(a[k], b[k]), k
    assert (out / "cells" / df["cell"][0] / "breaks.csv").read_text() == (run_out / "breaks.csv").read_text()
    # the cell's folder holds exactly the files of that run
    cell_dir = out / "cells" / df["cell"][0]
    assert sorted(p.relative_to(cell_dir) for p in cell_dir.rglob("*")) == \
        sorted(p.relative_to(run_out) for p in run_out.rglob("*"))


@pytest.mark.parametrize("args,needle", [
    (["--vary", "cement.colour=1,2"], "colour"),
    (["--vary", "cement.stiffness="], "empty"),
    (["--vary", "cement.stiffness=1,,2"], "empty value"),
    (["--vary", "cement.stiffness=a:b:3"], "finite number"),
    (["--vary", "cement.stiffness=1:2:x"], "integer"),
    (["--vary", "cement.stiffness=-1:2:3:log"], "log range"),
    (["--vary", "cement.stiffness=100:200:300"], "--yes"),
    (["--vary", "cement.stiffness=100,200", "--vary", "cement.peak_ratio=1.1", "--zip"], "same length"),
    (["--vary", "cement.stiffness=100,200", "--scheduler", "tcp://127.0.0.1:9"], "cannot reach"),
    ([], "nothing to vary"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tiny, tmp_path, monkeypatch, capsys, args, needle):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    monkeypatch.setattr("tcement.sweep.cluster.CONNECT_TIMEOUT_S", 2.0)
    before = sorted(p.name for p in tmp_path.iterdir())
    rc = main(["sweep", str(tiny), *args])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("tcement: error: ") and needle in lines[0], err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_sweep_file_with_seeds_and_bad_sweep_files(tmp_path, tiny, client, capsys):
    from tcement.sweep.spec import SweepError, build_spec, load_sweep_file

    f = tmp_path / "s.yaml"
    f.write_text(f"base: {tiny.name}\nvary:\n  cement.stiffness: {{min: 500, max: 2000, num: 3, log: true}}\n"
                 "seeds: [0, 1]\nmode: grid\n")
    spec = build_spec(**load_sweep_file(f))
    assert spec.keys == ["cement.stiffness", "simulation.seed"]
    assert [c.values["cement.stiffness"] for c in spec.cells] == [500, 500, 1000, 1000, 2000, 2000]
    assert len({c.id for c in spec.cells}) == 6
    for text, needle in [("base: nothing.yaml\nvary: {cement.stiffness: [1]}\n", "no such file"),
                         (f"base: {tiny.name}\nvary: {{cement.stiffness: []}}\n", "empty"),
                         (f"base: {tiny.name}\nvary: {{cement.stiffness: [1]}}\nmode: spiral\n", "mode"),
                         (f"base: {tiny.name}\nvary: {{cement.stiffness: [1]}}\ncolour: red\n", "unknown key")]:
        f.write_text(text)
        with pytest.raises(ValueError) as e:
            build_spec(**load_sweep_file(f))
        assert needle in str(e.value) and "\n" not in str(e.value)
    # another sweep in the same folder is refused, never overwritten
    out = tmp_path / "sw"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match="holds no sweep"):
        tcement.sweep(tiny, vary={"cement.stiffness": [900]}, client=client, out=out)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_resume_rebuilds_a_done_cell_whose_folder_was_lost(tiny, tmp_path, client):
    """cells/<id>.json says ok but cells/<id>/ is gone: the rerun counts the cell as not done and
    runs it again, so its folder holds the same files (and the same bits) once more."""
    import shutil

    out = tmp_path / "sw"
    kw = dict(vary={"cement.stiffness": [900]}, client=client, out=out, outputs=NO_STILL,
              set="simulation.duration=0.02")
    df = tcement.sweep(tiny, log=lambda m: None, **kw)
    assert df["status"].tolist() == ["ok"], df[["status", "error"]]
    cell = out / "cells" / df["cell"][0]
    files = sorted(p.relative_to(cell) for p in cell.rglob("*"))
    assert set(OUTPUT_NAMES) - {"trajectory.h5"} <= {str(f) for f in files}
    final = np.load(cell / "state_final.npz")["positions"]
    shutil.rmtree(cell)
    assert cell.with_suffix(".json").is_file()  # its row still says done
    msgs = []
    df2 = tcement.sweep(tiny, log=msgs.append, **kw)
    assert "0 done before, 1 to run" in msgs[0], msgs[0]
    assert df2["status"].tolist() == ["ok"]
    assert sorted(p.relative_to(cell) for p in cell.rglob("*")) == files
    assert np.array_equal(np.load(cell / "state_final.npz")["positions"], final)


def test_cell_ids_depend_on_the_outputs_and_a_rerun_with_other_outputs_is_refused(tiny, tmp_path, client):
    """The id hashes the output choices too: ``still`` (never written into the cell's config)
    and each other ``outputs:`` key give other ids. A sweep run again into its folder with other
    outputs is refused in one line naming them, and the folder is left as it was."""
    from tcement.sweep.spec import SweepError, build_spec, parse_vary

    axes = [parse_vary("cement.stiffness=900")]
    base = build_spec(tiny, axes, outputs={"still": False})
    others = [{"still": True}, {"still": False, "video": True}, {"still": False, "frames": True},
              {"still": False, "plots": True}, {"still": False, "resolution": [32, 24]}]
    ids = [base.cells[0].id] + [build_spec(tiny, axes, outputs=o).cells[0].id for o in others]
    assert len(set(ids)) == len(ids), ids
    assert build_spec(tiny, axes, outputs={"still": False}).cells[0].id == ids[0]  # and only on them
    # the config text of a cell does not say `still`: only the hash does
    assert base.cells[0].config_text == build_spec(tiny, axes, outputs={"still": True}).cells[0].config_text
    out = tmp_path / "sw"
    df = tcement.sweep(tiny, vary={"cement.stiffness": [900]}, client=client, out=out, outputs={"still": False},
                       set="simulation.duration=0.02", log=lambda m: None)
    assert df["status"].tolist() == ["ok"]
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(SweepError) as e:
        tcement.sweep(tiny, vary={"cement.stiffness": [900]}, client=client, out=out, outputs={"still": True},
                      set="simulation.duration=0.02", log=lambda m: None)
    msg = str(e.value)
    assert "\n" not in msg and str(out) in msg and "still: False there, True here" in msg, msg
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert not any(p.name.startswith("still_") for p in out.rglob("*"))


def test_a_killed_workers_scratch_folder_goes_even_before_its_parent_reaps_it(tmp_path, monkeypatch):
    """A worker killed mid-cell stays a zombie until its nanny waits for it, and the scheduler may
    hand its cell to another worker before that: the next cell removes the dead worker's scratch
    folder all the same, and leaves a live process's alone."""
    from tcement.sweep import cells

    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path))
    pid = os.fork()
    if pid == 0:
        os._exit(0)  # dead at once; not reaped below until the check has run: a zombie
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        for _ in range(200):  # until the child has exited (its state is Z)
            if cells._gone(pid):
                break
            time.sleep(0.01)
        dead_dir = tmp_path / f"tcement-cell-{pid}-c0-x"
        live_dir = tmp_path / f"tcement-cell-{live.pid}-c1-y"
        dead_dir.mkdir()
        live_dir.mkdir()
        cells._clean_stale_scratch()
        assert not dead_dir.exists() and live_dir.exists()
    finally:
        live.kill()
        live.wait()
        os.waitpid(pid, 0)
