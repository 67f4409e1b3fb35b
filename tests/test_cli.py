"""The ``tcement`` command line, run as a user would (``python -m tcement.cli``)."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
MEDIUM = ROOT / "configs" / "column_breaks_in_three.yaml"
DROP = """# a cube dropped on the ground: the smallest scene that runs
scene:
  blocks:
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.0, 0.0, 0.05]
cement: {enabled: false}
environment:
  friction: {static: 0.6, kinetic: 0.5}
simulation: {dt: 2.0e-4, duration: 0.2}
"""


def cli(*args, cwd=None, timeout=240):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    env.pop("TCEMENT_DEBUG", None)
    p = subprocess.run([sys.executable, "-m", "tcement.cli", *map(str, args)], capture_output=True, text=True,
                       cwd=cwd or ROOT, env=env, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def one_line_error(rc, out, err):
    assert rc != 0
    assert "Traceback" not in out + err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("tcement: error: ")
    return lines[0]


@pytest.fixture
def drop(tmp_path):
    p = tmp_path / "drop.yaml"
    p.write_text(DROP)
    return p


@pytest.mark.parametrize("cmd", ["validate", "run"])
@pytest.mark.parametrize("edit,needle", [
    ("simulation: {dt: 2.0e-4, duration: 0.2, colour: red}", "unknown key 'colour'"),
    ("simulation: {dt: 2.0e-4, duration: soon}", "simulation.duration"),
    ("MASS", "scene.blocks[0].atom.mass"),
    ("simulation: {dt: 0.05, duration: 0.2}", "stability bound"),
])
def test_bad_configs_exit_nonzero_with_one_line(tmp_path, cmd, edit, needle):
    text = DROP.replace("mass: 0.01", "mass: -0.01") if edit == "MASS" else \
        DROP.replace("simulation: {dt: 2.0e-4, duration: 0.2}", edit)
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    args = [cmd, p] + (["--out", tmp_path / "out", "--no-video"] if cmd == "run" else [])
    line = one_line_error(*cli(*args))
    assert needle in line and str(p) in line
    assert not (tmp_path / "out" / "summary.json").exists()


def test_missing_file_and_bad_options(tmp_path):
    line = one_line_error(*cli("run", tmp_path / "nothing.yaml", "--no-video"))
    assert "no such file" in line
    line = one_line_error(*cli("validate", MEDIUM, "--set", "simulation.dt"))
    assert "key.path=value" in line
    line = one_line_error(*cli("run", MEDIUM, "--arch", "tpu"))
    assert "--arch" in line
    rc, out, err = cli("frobnicate")
    one_line_error(rc, out, err)


def test_help_and_validate_ok():
    rc, out, err = cli("--help")
    assert rc == 0 and "validate" in out and "run" in out and "atoms" in out
    rc, out, err = cli("run", "--help")
    assert rc == 0 and "--set" in out and "--force" in out and "--frames-only" in out
    rc, out, err = cli("validate", MEDIUM)
    assert rc == 0, err
    assert "ok" in out and "419 masses" in out


def test_atoms_table_and_json():
    rc, out, err = cli("atoms")
    assert rc == 0 and "hex_triple" in out
    rc, out, err = cli("atoms", "--json")
    assert rc == 0
    rows = {r["name"]: r for r in json.loads(out[out.index("[\n"):])}
    assert rows["hex_triple"]["masses"] == 52 and rows["lego"]["masses"] == 53


def test_run_writes_the_outputs(tmp_path, drop):
    out = tmp_path / "run"
    rc, so, se = cli("run", drop, "--out", out, "--no-video", "--set", "simulation.seed=3")
    assert rc == 0, se
    assert "Traceback" not in so + se
    for name in ("metrics.csv", "summary.json", "breaks.csv", "config.resolved.yaml"):
        assert (out / name).is_file(), name
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert len(rows) == 1 + 5  # frame 0 and 0.2 s at 25 fps
    for col in ("t", "kinetic", "potential", "total", "broken_links", "fragments"):
        assert col in rows[0]
    s = json.loads((out / "summary.json").read_text())
    for key in ("masses", "links", "cement_links", "broken_links", "fragments_final", "steps", "dt", "wall_time_s",
                "steps_per_s", "tcement_version", "seed"):
        assert key in s, key
    assert s["masses"] == 9 and s["seed"] == 3 and s["steps"] == 1000 and s["dt"] == 2e-4
    resolved = (out / "config.resolved.yaml").read_text()
    assert "# tcement_version:" in resolved and "seed: 3" in resolved
    assert not list(out.glob(".*tmp"))  # no temporary file left behind
    # the complete final state: 1000 steps, the cube fallen from 5 cm (its top corners started at
    # 7 cm; it has hit the ground and bounced), its last kinetic energy the one in metrics.csv
    st = np.load(out / "state_final.npz")
    assert int(st["step"]) == 1000 and float(st["time"]) == pytest.approx(0.2)
    x, xp = st["positions"], st["previous_positions"]
    assert x.shape == xp.shape == (9, 3) and np.all(np.isfinite(x))
    cube = x[:8]
    assert cube[:, 2].min() > -0.005 and cube[:, 2].max() < 0.045
    v = (x[:8] - xp[:8]) / s["dt"]
    kin = 0.5 * 0.01 * float(np.sum(v * v))
    assert kin == pytest.approx(float(rows[-1]["kinetic"]), rel=1e-6)
    for name in ("energy.png", "fracture.png"):
        assert (out / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_existing_output_folder_is_left_untouched_without_force(tmp_path, drop):
    out = tmp_path / "busy"
    out.mkdir()
    keep = out / "notes.txt"
    keep.write_text("mine")
    line = one_line_error(*cli("run", drop, "--out", out, "--no-video"))
    assert "--force" in line
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"] and keep.read_text() == "mine"
    rc, so, se = cli("run", drop, "--out", out, "--no-video", "--force", "--quiet")
    assert rc == 0, se
    assert (out / "summary.json").is_file() and keep.read_text() == "mine"


def test_default_output_folder_is_renders_config_name(tmp_path, drop):
    rc, so, se = cli("run", drop, "--no-video", "--quiet", cwd=tmp_path)
    assert rc == 0, se
    assert (tmp_path / "renders" / "drop" / "summary.json").is_file()


def test_frames_only_renders_when_vulkan_is_there_and_says_why_not_otherwise(tmp_path, drop):
    from tcement.render import rendering_available

    out = tmp_path / "frames"
    rc, so, se = cli("run", drop, "--out", out, "--frames-only", "--quiet", "--set", "output.resolution=[160, 96]")
    assert rc == 0, se
    assert "Traceback" not in so + se
    assert (out / "metrics.csv").is_file()
    ok, why = rendering_available()
    if ok:
        assert len(list((out / "frames").glob("frame_*.png"))) == 6
        assert not list(out.glob("*.mp4"))
    else:
        assert "rendering skipped" in se
