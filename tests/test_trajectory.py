"""trajectory.h5 (``output.trajectory`` / ``tcement run --trajectory``): what it holds against the
run's other outputs, a SIGKILL that leaves it readable, and ``--resume`` that continues it into
the file an uninterrupted run writes."""

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from test_reliability import MEDIUM, ROOT, _env, cli


def h5_items(path: Path) -> dict:
    """Every dataset (as numpy) and attribute of an HDF5 file, keyed by path."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            for k, v in obj.attrs.items():
                out[f"{name}@{k}"] = v
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[...]
        for k, v in f.attrs.items():
            out[f"/@{k}"] = v
        f.visititems(visit)
    return out


def assert_same_h5(a: Path, b: Path):
    ia, ib = h5_items(a), h5_items(b)
    assert ia.keys() == ib.keys()
    for k in ia:
        va, vb = np.asarray(ia[k]), np.asarray(ib[k])
        assert va.dtype == vb.dtype and va.shape == vb.shape and np.array_equal(va, vb), k


@pytest.fixture(scope="module")
def medium_run(tmp_path_factory):
    from tcement.config import load_config
    from tcement.run import run

    out = tmp_path_factory.mktemp("traj") / "run"
    cfg = load_config(MEDIUM, ["simulation.duration=0.5", "output.plots=false", "output.trajectory=true"])
    summary = run(cfg, out_dir=out, render=False, progress=False, log=lambda m: None)
    return out, summary


def test_trajectory_holds_the_frames_breaks_and_fragments_of_the_run(medium_run):
    out, s = medium_run
    assert s["trajectory"] == "trajectory.h5"
    with h5py.File(out / "trajectory.h5", "r") as f:
        a = f.attrs
        assert a["format"] == "tcement-trajectory" and a["version"] == 1 and bool(a["complete"])
        assert a["fps"] == s["fps"] and a["steps_per_frame"] == s["steps_per_frame"]
        n = int(a["n_frames"])
        assert n == s["frames"] == f["frames/positions"].shape[0] == f["frames/fragment"].shape[0]
        assert f["frames/positions"].dtype == np.float32 and f["frames/positions"].shape[1:] == (s["masses"], 3)
        assert f["frames/positions"].chunks[0] == 1 and f["frames/positions"].compression == "gzip"
        rows = list(csv.DictReader(open(out / "metrics.csv")))
        assert np.allclose(f["frames/time"][...], [float(r["t"]) for r in rows], rtol=0, atol=1e-8)
        steps = f["frames/step"][...]
        assert np.all(np.diff(steps) == s["steps_per_frame"]) and steps[-1] == s["steps"]
        final = np.load(out / "state_final.npz")
        assert np.array_equal(f["frames/positions"][-1], final["positions"].astype(np.float32))
        v = (final["positions"] - final["previous_positions"]) / s["dt"]
        assert np.array_equal(f["frames/velocities"][-1], v.astype(np.float32))
        # break steps: the break log, filled in as the links broke
        bs = f["links/break_step"][...]
        breaks = list(csv.DictReader(open(out / "breaks.csv")))
        assert len(breaks) == s["broken_links"] > 10
        assert sorted(int(b["step"]) for b in breaks) == sorted(bs[bs >= 0].tolist())
        assert all(bs[int(b["link"])] == int(b["step"]) for b in breaks)
        assert np.all(f["links/type"][...][bs >= 0] == 3)  # only cement breaks
        # fragments per frame: as metrics.csv counts them, supports at -1
        frag = f["frames/fragment"][...]
        counts = [len(set(r[r >= 0].tolist())) for r in frag]
        assert counts == [int(r["fragments"]) for r in rows]
        sup = f["atoms/support"][...].astype(bool)
        assert np.all(frag[:, sup] == -1) and np.all(frag[:, ~sup] >= 0)
        assert sorted(np.bincount(frag[-1][frag[-1] >= 0]).tolist(), reverse=True) == s["fragment_sizes_final"]
        assert f["masses/atom"].shape == (s["masses"],) and f["links/pairs"].shape == (s["links"], 2)
        names = [x.decode() for x in f["atoms/name"][...]]
        assert "hex_triple" in names and "ground" in names
        e = f["environment"].attrs
        assert e["pendulum_bob"] >= 0 and e["ground_height"] == 0.0


def test_a_run_without_trajectory_writes_none_and_force_removes_an_old_one(medium_run, tmp_path):
    from tcement.config import load_config
    from tcement.run import run

    out = tmp_path / "again"
    out.mkdir()
    (out / "trajectory.h5").write_bytes(b"an old trajectory")
    (out / "export").mkdir()
    (out / "export" / "old.xyz").write_text("stale")
    cfg = load_config(MEDIUM, ["simulation.duration=0.08", "output.plots=false"])
    s = run(cfg, out_dir=out, force=True, render=False, progress=False, log=lambda m: None)
    assert s["trajectory"] is None
    assert not (out / "trajectory.h5").exists() and not (out / "export").exists()


def test_sigkill_leaves_a_readable_trajectory_and_resume_continues_it(tmp_path):
    """Killed after a few checkpoints: the file opens and its frames are those of a run never
    stopped; ``--resume`` cuts it back to the checkpoint and ends with the same datasets."""
    base = [MEDIUM, "--set", "simulation.duration=0.8", "--set", "output.plots=false", "--no-video", "--quiet",
            "--trajectory"]
    ref = tmp_path / "ref"
    rc, _, err = cli("run", *base, "--out", ref, "--checkpoint-every", "4")
    assert rc == 0, err
    assert "\n  trajectory: true\n" in (ref / "config.resolved.yaml").read_text()  # --trajectory is recorded
    cut = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "tcement.cli", "run", *map(str, base), "--out", str(cut),
                             "--checkpoint-every", "5"], cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    ck = cut / "checkpoint" / "state.npz"
    h5 = cut / "trajectory.h5"

    def ck_frame():
        try:
            with np.load(ck) as z:
                return json.loads(str(z["__meta__"]))["frame"]
        except Exception:
            return -1

    def traj_frames():  # peeks at the file being written (no lock); a failed read counts as none
        try:
            with h5py.File(h5, "r", locking=False) as f:
                return int(f.attrs["n_frames"])
        except Exception:
            return -1

    t0 = time.monotonic()
    # kill two frames or more past a checkpoint (and two before the next), so that the resume has
    # frames to cut away
    while not (ck_frame() >= 5 and traj_frames() >= ck_frame() + 3):
        assert proc.poll() is None, f"the run ended before the kill: {proc.stderr.read()}"
        assert time.monotonic() - t0 < 240, "timed out waiting for the run"
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL and not (cut / "summary.json").exists()
    last_ck = ck_frame()
    with h5py.File(ref / "trajectory.h5", "r") as fr, h5py.File(h5, "r") as fc:
        n = int(fc.attrs["n_frames"])
        assert not fc.attrs["complete"] and last_ck + 2 <= n < int(fr.attrs["n_frames"]) == 21
        for k in ("positions", "velocities", "fragment", "time", "step"):
            assert fc["frames"][k].shape[0] >= n
            assert np.array_equal(fc["frames"][k][:n], fr["frames"][k][:n]), k
    rc, _, err = cli("run", "--resume", cut, "--quiet")
    assert rc == 0, err
    assert_same_h5(ref / "trajectory.h5", cut / "trajectory.h5")
    s = json.loads((cut / "summary.json").read_text())
    assert s["resumed_from_frame"] == last_ck and s["trajectory"] == "trajectory.h5"


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A run interrupted at frame 4 (Ctrl-C, checkpoint at frame 2) with its trajectory.h5, which
    then holds frames 0..3. Tests change a copy (:func:`copy_of`)."""
    from tcement.config import load_config
    from tcement.run import RunInterrupted, outcome, run

    out = tmp_path_factory.mktemp("interrupted") / "r"
    cfg = load_config(MEDIUM, ["simulation.duration=0.2", "output.plots=false", "output.trajectory=true"])
    orig = outcome.Tracker.measure

    def measure(self, frame):
        if frame == 4:
            raise KeyboardInterrupt
        return orig(self, frame)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(outcome.Tracker, "measure", measure)
        with pytest.raises(RunInterrupted):
            run(cfg, out_dir=out, render=False, progress=False, log=lambda m: None, checkpoint_every=2)
    return out


def copy_of(run_dir: Path, tmp_path: Path) -> Path:
    import shutil

    return Path(shutil.copytree(run_dir, tmp_path / run_dir.name))


def resume_error(out: Path) -> str:
    """``tcement run --resume out`` must stop with exit code 2 and one error line; returns it."""
    rc, _, err = cli("run", "--resume", out)
    lines = [ln for ln in err.splitlines() if ln.startswith("tcement: error")]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_resume_refuses_a_missing_trajectory_in_one_line(interrupted, tmp_path):
    """The trajectory.h5 of the interrupted run is lost: --resume cannot give the frames before
    the checkpoint and says so."""
    out = copy_of(interrupted, tmp_path)
    assert (out / "checkpoint" / "state.npz").is_file()
    with h5py.File(out / "trajectory.h5", "r") as f:  # closed cleanly on the interrupt
        assert int(f.attrs["n_frames"]) == 4 and not f.attrs["complete"]
    (out / "trajectory.h5").unlink()
    assert "trajectory.h5" in resume_error(out)


def test_resume_refuses_a_trajectory_shorter_than_the_checkpoint(interrupted, tmp_path):
    """The checkpoint is frame 2, so --resume needs frames 0..2 of trajectory.h5. A file whose
    datasets hold only 2 (even with n_frames still saying 4) is refused in one line naming the
    file and what it holds, never grown with empty frames, and left as it was."""
    out = copy_of(interrupted, tmp_path)
    h5 = out / "trajectory.h5"
    with h5py.File(h5, "r+") as f:
        for k in ("time", "step", "positions", "velocities", "fragment"):
            f["frames"][k].resize(2, axis=0)
        assert int(f.attrs["n_frames"]) == 4
    before = h5_items(h5)
    line = resume_error(out)
    assert str(h5) in line and "holds 2 frames" in line and "needs 3 frames" in line, line
    after = h5_items(h5)
    assert after.keys() == before.keys() and all(np.array_equal(after[k], before[k]) for k in before)
    assert not (out / "summary.json").exists() and (out / "checkpoint" / "state.npz").is_file()
