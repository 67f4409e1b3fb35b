"""Reliability of runs end to end: checkpoints and ``--resume`` after a SIGKILL, bit-identical
results across thread counts and repeated runs, blow-ups that stop cleanly, snapshots that
refuse the wrong scene."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tcement.run import RUN_DEPENDENT_KEYS

ROOT = Path(__file__).resolve().parents[1]
MEDIUM = ROOT / "configs" / "column_breaks_in_three.yaml"
SMALL_FRAMES = ["--set", "output.resolution=[320, 180]", "--set", "output.plots=false"]


def _env():
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    env.pop("TCEMENT_DEBUG", None)
    return env


def cli(*args, timeout=300):
    p = subprocess.run([sys.executable, "-m", "tcement.cli", *map(str, args)], capture_output=True, text=True,
                       cwd=ROOT, env=_env(), timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def rendering():
    from tcement.render import rendering_available

    return rendering_available()[0]


def wait_for(pred, proc, timeout=240.0):
    t0 = time.monotonic()
    while not pred():
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (rc {proc.returncode}) before it could be killed: "
                                 f"{proc.stderr.read() if proc.stderr else ''}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            raise AssertionError("timed out waiting for the run")
        time.sleep(0.05)


def same_outputs(a: Path, b: Path, video_name: str | None):
    for name in ("metrics.csv", "breaks.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    sa, sb = np.load(a / "state_final.npz"), np.load(b / "state_final.npz")
    assert sorted(sa.files) == sorted(sb.files)
    for k in sa.files:
        assert sa[k].dtype == sb[k].dtype and np.array_equal(sa[k], sb[k]), k
    ja, jb = (json.loads((p / "summary.json").read_text()) for p in (a, b))
    assert ja.keys() == jb.keys()
    diff = [k for k in ja if k not in RUN_DEPENDENT_KEYS and ja[k] != jb[k]]
    assert not diff, diff
    if video_name is not None:
        assert (a / video_name).read_bytes() == (b / video_name).read_bytes()


def kill_midway(out: Path, args: list, progress: callable, at_least: int):
    """Start ``tcement run`` and SIGKILL it once a checkpoint exists and ``progress()`` (frames
    written) reaches ``at_least``; check that it was killed before the end."""
    proc = subprocess.Popen([sys.executable, "-m", "tcement.cli", "run", *map(str, args)], cwd=ROOT, env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ck = out / "checkpoint" / "state.npz"
    wait_for(lambda: ck.is_file() and progress() >= at_least, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "summary.json").exists(), "the run finished before the kill"
    assert not any(p.suffix == ".mp4" for p in out.iterdir()), "a video under its final name after a kill"
    return ck


def count_pngs(d: Path) -> int:
    return len(list(d.glob("frame_*.png"))) if d.is_dir() else 0


def test_sigkill_then_resume_gives_the_outputs_of_an_uninterrupted_run(tmp_path):
    """The medium column (collisions, friction, cement breaking) with frames and video: killed
    after a few checkpoints, resumed, compared byte for byte with a run that was never stopped
    (and that checkpointed at another interval)."""
    base = [MEDIUM, "--set", "simulation.duration=0.8", *SMALL_FRAMES, "--quiet"]
    ref = tmp_path / "ref"
    rc, _, err = cli("run", *base, "--out", ref, "--checkpoint-every", "5")
    assert rc == 0, err
    assert not (ref / "checkpoint").exists()  # removed at a good end
    cut = tmp_path / "cut"
    kill_midway(cut, [*base, "--out", cut, "--checkpoint-every", "3"], lambda: count_pngs(cut / "frames"), 8)
    meta_frames = count_pngs(cut / "frames")
    rc, out, err = cli("run", "--resume", cut, "--quiet")
    assert rc == 0, err
    assert "Traceback" not in out + err
    assert "resuming column_breaks_in_three at frame" in err
    video = "column_breaks_in_three.mp4" if rendering() else None
    same_outputs(ref, cut, video)
    if video:
        assert meta_frames < count_pngs(ref / "frames") == count_pngs(cut / "frames") == 21
        for p in sorted((ref / "frames").glob("*.png")):
            assert p.read_bytes() == (cut / "frames" / p.name).read_bytes(), p.name
    s = json.loads((cut / "summary.json").read_text())
    assert 3 <= s["resumed_from_frame"] < 21 and s["resumed_from_frame"] % 3 == 0
    assert not (cut / "checkpoint").exists()
    # resuming a finished run says so, in one line
    rc, _, err = cli("run", "--resume", cut)
    assert rc == 2 and err.startswith("tcement: error: ") and "finished" in err and len(err.splitlines()) == 1


@pytest.mark.skipif(not rendering(), reason="needs Vulkan (lavapipe) for the video")
def test_resume_of_a_video_only_run_reencodes_from_the_checkpoint_frames(tmp_path):
    base = [MEDIUM, "--set", "simulation.duration=0.6", "--set", "output.frames=false", *SMALL_FRAMES, "--quiet"]
    ref = tmp_path / "ref"
    rc, _, err = cli("run", *base, "--out", ref, "--checkpoint-every", "0")
    assert rc == 0, err
    cut = tmp_path / "cut"
    cache = cut / "checkpoint" / "frames"
    kill_midway(cut, [*base, "--out", cut, "--checkpoint-every", "4"], lambda: count_pngs(cache), 6)
    rc, _, err = cli("run", "--resume", cut, "--quiet")
    assert rc == 0, err
    same_outputs(ref, cut, "column_breaks_in_three.mp4")
    assert not (cut / "frames").exists() and not (cut / "checkpoint").exists()


def test_resume_refuses_other_options_and_missing_checkpoints(tmp_path):
    rc, _, err = cli("run", "--resume", tmp_path / "nothing")
    assert rc == 2 and "no such run folder" in err and len(err.splitlines()) == 1
    rc, _, err = cli("run", "--resume", tmp_path, "--set", "simulation.dt=1e-5")
    assert rc == 2 and "--set" in err and len(err.splitlines()) == 1
    rc, _, err = cli("run")
    assert rc == 2 and "CONFIG" in err


def test_one_and_two_threads_and_two_runs_in_a_row_are_bit_identical(tmp_path):
    """Gather sums in a fixed order, sorted neighbour lists, no float atomics: the thread count
    and the run cannot change a bit, on a scene with cement breaking, collisions, ground
    friction and a pendulum."""
    outs = []
    for k, threads in enumerate((1, 2, 2)):
        out = tmp_path / f"t{threads}_{k}"
        rc, _, err = cli("run", MEDIUM, "--set", "simulation.duration=0.5", "--set", f"simulation.threads={threads}",
                         "--no-video", "--quiet", "--out", out)
        assert rc == 0, err
        outs.append(out)
    s = json.loads((outs[0] / "summary.json").read_text())
    assert s["broken_links"] > 20 and s["fragments_final"] >= 3  # the scene did break
    assert s["grid"]["grid_rebuilds"] > 5
    for o in outs[1:]:
        same_outputs(outs[0], o, None)


BLOWUP = """scene:
  blocks:
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.0, 0.0, 0.05]
cement: {enabled: false}
simulation: {dt: 0.01, duration: 1.0, check_stability: false}
output: {plots: false}
"""


def test_a_blow_up_stops_the_run_with_step_mass_and_cause_and_keeps_the_outputs(tmp_path):
    cfg = tmp_path / "boom.yaml"
    cfg.write_text(BLOWUP)
    rc, _, err = cli("validate", cfg)
    assert rc == 0 and "warning" in err and "stability bound" in err
    out = tmp_path / "boom"
    rc, so, err = cli("run", cfg, "--out", out, "--no-video", "--quiet")
    assert rc == 1
    assert "Traceback" not in so + err
    line = [ln for ln in err.splitlines() if ln.startswith("tcement: error: ")]
    assert len(line) == 1, err
    for needle in ("blew up at step", "mass", "links", "time step", "bound"):
        assert needle in line[0], needle
    s = json.loads((out / "summary.json").read_text())
    assert s["error"].startswith("SimulationBlowUp")
    assert (out / "metrics.csv").is_file() and (out / "state_final.npz").is_file()
    assert s["steps"] < 100  # stopped at once, not after the whole second


def test_snapshot_restores_bit_for_bit_and_refuses_another_scene():
    import tcement as tc
    from tcement.config import load_config
    from tcement.scenes import build_scene

    cfg = load_config(MEDIUM, ["simulation.duration=0.3"])
    a = build_scene(cfg)
    a.step(1500)  # the bob is about to hit
    snap = a.get_state()
    a.step(2000)
    b = build_scene(cfg)
    b.set_state(snap)
    b.step(2000)
    sa, sb = a.get_state(), b.get_state()
    assert all(np.array_equal(sa[k], sb[k]) for k in sa)
    assert a.broken_links() == b.broken_links() > 0
    other = tc.SceneBuilder(gravity=(0, 0, -9.81))
    other.add_mass((0, 0, 1), mass=1.0)
    c = other.finalize(dt=1e-4)
    with pytest.raises(ValueError, match="another scene"):
        c.set_state(snap)
    for s in (a, b, c):
        s.close()
