"""Commands and options of the README that no other test runs, run as a user would
(``python -m tcement.cli``): ``--version``, ``run --frame T`` (the still), ``run --arch vulkan``,
``bench`` through the CLI, Ctrl-C and SIGTERM (exit 130, checkpoint kept, ``--resume`` gives the
outputs of an uninterrupted run), ``examples/medium_column.py``, ``python -m tcement.profile`` and
``python -m tcement.atoms.analysis``."""

import csv
import json
import signal
import subprocess
import sys

import numpy as np
import pytest

from test_cli import DROP
from test_reliability import MEDIUM, ROOT, _env, cli, same_outputs, wait_for

SMALL = ["--set", "output.resolution=[160, 96]", "--quiet"]


def rendering():
    from tcement.render import rendering_available

    return rendering_available()


needs_vulkan = pytest.mark.skipif(not rendering()[0], reason=f"no Vulkan: {rendering()[1]}")


@pytest.fixture(scope="module")
def drop(tmp_path_factory):
    d = tmp_path_factory.mktemp("drop")
    p = d / "drop.yaml"
    p.write_text(DROP)
    return p


@pytest.fixture(scope="module")
def frames_run(drop):
    """The drop scene on the CPU with every frame written (6 frames, 0.04 s apart)."""
    out = drop.parent / "frames"
    rc, _, err = cli("run", drop, "--out", out, "--frames-only", *SMALL)
    assert rc == 0, err
    return out


def test_version_is_the_package_version():
    import tcement

    rc, out, err = cli("--version")
    assert rc == 0, err
    assert f"tcement {tcement.__version__}" in out.splitlines()


@needs_vulkan
def test_frame_writes_one_still_equal_to_the_frame_at_that_time(drop, frames_run):
    out = drop.parent / "still"
    rc, so, err = cli("run", drop, "--out", out, "--frame", "0.1", *SMALL)
    assert rc == 0, err
    stills = sorted(out.glob("still_*.png"))
    # it stops at the first frame at or after T: frame 3, t = 0.12 s
    assert [p.name for p in stills] == ["still_0.120.png"]
    assert stills[0].read_bytes() == (frames_run / "frames" / "frame_00003.png").read_bytes()
    assert not (out / "frames").exists() and not list(out.glob("*.mp4"))
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [r["t"] for r in rows] == ["0", "0.04", "0.08", "0.12"]
    s = json.loads((out / "summary.json").read_text())
    assert s["still"] == str(stills[0]) and s["frames"] == 4
    from PIL import Image

    img = np.asarray(Image.open(stills[0]))
    assert img.shape[:2] == (96, 160) and len(np.unique(img.reshape(-1, img.shape[2]), axis=0)) > 10
    rc, _, err = cli("run", drop, "--out", out / "bad", "--frame", "-1", *SMALL)
    assert rc == 2 and "--frame" in err and len(err.strip().splitlines()) == 1


@needs_vulkan
def test_arch_vulkan_runs_the_same_scene(drop, frames_run):
    out = drop.parent / "vulkan"
    rc, _, err = cli("run", drop, "--out", out, "--arch", "vulkan", "--no-video", "--quiet")
    assert rc == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["arch"] == "vulkan" and s["steps"] == 1000
    a, b = np.load(out / "state_final.npz"), np.load(frames_run / "state_final.npz")
    # the same f32 scene on another backend: within f32 round-off of the CPU's result
    assert np.max(np.abs(a["positions"] - b["positions"])) < 1e-5


def test_bench_through_the_cli(tmp_path):
    out = tmp_path / "bench"
    rc, so, err = cli("bench", "core", "--quick", "--sizes", "small", "--precisions", "f32", "--threads", "1",
                      "--seconds", "0.05", "--out", out, timeout=600)
    assert rc == 0, err
    data = json.loads((out / "bench.json").read_text())
    rows = [r for r in data["rows"] if r.get("section") == "core"]
    assert len(rows) == 1, data["rows"]
    r = rows[0]
    assert r["masses"] == 1600 and r["precision"] == "f32" and r["threads"] == 1
    assert r["steps_per_s"] > 0 and r["link_steps_per_s"] == pytest.approx(r["steps_per_s"] * r["links"])
    assert (out / "report.md").is_file()


# ----------------------------------------------------------------------------- Ctrl-C and SIGTERM
SIGNAL_RUN = [MEDIUM, "--set", "simulation.duration=0.8", "--no-video", "--quiet"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("signals") / "ref"
    rc, _, err = cli("run", *SIGNAL_RUN, "--out", out, "--checkpoint-every", "0")
    assert rc == 0, err
    return out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_interrupt_exits_130_keeps_the_checkpoint_and_resume_gives_the_same_outputs(sig, uninterrupted):
    out = uninterrupted.parent / f"cut_{sig.name}"
    # a shell starts background jobs with SIGINT ignored, and Python then installs no Ctrl-C
    # handler: give the run the default disposition, as a terminal would
    proc = subprocess.Popen([sys.executable, "-m", "tcement.cli", "run", *map(str, SIGNAL_RUN), "--out", str(out),
                             "--checkpoint-every", "2"], cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    ck = out / "checkpoint" / "state.npz"
    wait_for(ck.is_file, proc)  # written atomically: a signal now finds a whole checkpoint
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("tcement: error: ")]
    assert len(lines) == 1 and "interrupted at frame" in lines[0] and f"--resume {out}" in lines[0], err
    assert ck.is_file(), "the checkpoint must survive an interruption"
    assert not (out / "summary.json").exists(), "the run finished before the signal"
    rc, _, err = cli("run", "--resume", out, "--quiet")
    assert rc == 0, err
    same_outputs(uninterrupted, out, None)
    assert json.loads((out / "summary.json").read_text())["resumed_from_frame"] >= 2
    assert not (out / "checkpoint").exists()


# ----------------------------------------------------------------------------- scripts
def script(*args, timeout=300):
    p = subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=ROOT, env=_env(),
                       timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def test_example_medium_column_matches_the_config(tmp_path):
    rc, out, err = script(ROOT / "examples" / "medium_column.py", "--duration", "0.08", "--check")
    assert rc == 0, err
    assert "same final state as tc.build_scene(config): True" in out
    assert "419 masses" in out and "1 fragment(s)" in out


def test_profile_module_writes_the_kernel_profile(tmp_path):
    out = tmp_path / "profile"
    rc, so, err = script("-m", "tcement.profile", "--out", out, "--samples", "60")
    assert rc == 0, err
    rows = list(csv.DictReader(open(out / "profile.csv")))
    assert len(rows) == 60 and {r["zone"] for r in rows} == {"1", "2", "3", "4"}
    f = np.array([float(r["force_formula_N"]) for r in rows])
    k = np.array([float(r["force_kernel_N"]) for r in rows])
    assert np.allclose(k, f, rtol=1e-6, atol=1e-9 * np.abs(f).max())
    assert (out / "profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "max |kernel - formula|" in so


def test_atoms_analysis_module_prints_the_report():
    from tcement.atoms.analysis import REPORT_TABLE

    rc, out, err = script("-m", "tcement.atoms.analysis", timeout=300)
    assert rc == 0, err
    out = "\n".join(ln for ln in out.splitlines() if not ln.startswith("[Taichi]"))
    assert out.startswith(REPORT_TABLE) and "Which atoms need prestress" in out
