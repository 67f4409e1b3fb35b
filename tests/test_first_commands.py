"""A new user's first commands, run as real subprocesses: stdout carries only tcement's own output
(no Taichi banner; machine-readable output is parseable), the commands that do not simulate do not
import Taichi, an error states the allowed values once, and the still of every shipped config is
framed on its objects (they cover at least half the frame's width or height)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
# scene configs (a sweep definition has base + vary instead of a scene)
CONFIGS = [p for p in sorted((ROOT / "configs").glob("*.yaml")) if "vary:" not in p.read_text()]
SHIPPED = ["column_breaks_in_three", "column_resists", "column_shatters", "wall_hexa", "wall_lego"]


def tcement(*args, cwd=None, importtime=False, timeout=300):
    """Run the installed ``tcement`` script (``python -m tcement.cli`` where there is none)."""
    script = Path(sys.executable).with_name("tcement")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "tcement.cli"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    for k in ("TCEMENT_DEBUG", "ENABLE_TAICHI_HEADER_PRINT", "PYTHONPROFILEIMPORTTIME"):
        env.pop(k, None)
    if importtime:
        env["PYTHONPROFILEIMPORTTIME"] = "1"  # python -X importtime: one stderr line per imported module
    p = subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True, cwd=cwd or ROOT, env=env,
                       timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def imported(stderr: str) -> set:
    """Module names from ``-X importtime`` lines (``import time: self | cumulative | name``)."""
    return {ln.rsplit("|", 1)[-1].strip() for ln in stderr.splitlines() if ln.startswith("import time:")}


def test_the_paper_scenes_are_among_the_shipped_configs():
    assert set(SHIPPED) <= {c.stem for c in CONFIGS}


def test_atoms_json_is_the_whole_stdout_and_taichi_is_not_imported():
    rc, out, err = tcement("atoms", "--json", importtime=True)
    assert rc == 0, err
    rows = json.loads(out)
    assert [r["name"] for r in rows][:2] == ["cube", "parallelepiped"] and all(r["masses"] > 0 for r in rows)
    mods = imported(err)
    assert "tcement.atoms.base" in mods  # (a package imported by importlib has no line of its own)
    assert not any(m == "taichi" or m.startswith("taichi.") for m in mods)


@pytest.mark.parametrize("args", [["--help"], ["--version"], ["atoms"], ["validate", "configs/wall_hexa.yaml"]],
                         ids=lambda a: " ".join(a))
def test_commands_that_do_not_simulate_do_not_import_taichi(args):
    rc, out, err = tcement(*args, importtime=True)
    assert rc == 0, err
    assert out.strip() and "[Taichi]" not in out
    mods = imported(err)
    assert "tcement.cli" in mods
    assert not any(m == "taichi" or m.startswith("taichi.") for m in mods), sorted(m for m in mods if "taichi" in m)


def test_validate_prints_only_its_line():
    rc, out, err = tcement("validate", CONFIGS[0])
    assert rc == 0, err
    assert "[Taichi]" not in out
    assert out.splitlines() == [out.strip()] and out.startswith(f"{CONFIGS[0]}: ok: ")


def test_an_unknown_value_lists_the_allowed_values_once(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("scene: {columns: [{atom: {type: cubee}}]}\n")
    rc, out, err = tcement("validate", bad)
    assert rc == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcement: error: "), err
    line = lines[0]
    assert "scene.columns[0].atom.type" in line and "'cubee'" in line
    for name in ("'parallelepiped'", "'lego'", "'hex_triple'", "'helix'"):
        assert line.count(name) == 1, line
    assert line.count("'cube'") == 2 and line.endswith("did you mean 'cube'?"), line  # the list, the hint
    rc, out, err = tcement("validate", bad, "--set", "scene.columns.0.atom.type=cube",
                           "--set", "simulation.precision=f16")
    assert rc == 2 and err.count("'f32'") == 1 and err.count("'f64'") == 1 and "--set simulation.precision=f16:" in err, err


def test_bench_keeps_its_lines_on_stdout_and_taichi_off_it():
    rc, out, err = tcement("bench", "core", "--quick", "--no-write", "--seconds", "0.02", "--sizes", "small",
                           "--precisions", "f32", "--threads", "1")
    assert rc == 0, err
    assert "[Taichi]" not in out
    assert out.startswith("tcement bench core") and "core_small" in out and "steps/s" in out


def coloured_box(png: Path):
    """(x0, y0, x1, y1) of the coloured pixels of an image: the atoms, cement lines and bob. The
    background (sky gradient, checkered ground, fog) is grey: its channels differ by < 60 / 255."""
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB")).astype(int)
    mask = (a.max(axis=2) - a.min(axis=2)) > 60
    ys, xs = np.nonzero(mask)
    assert len(xs), f"{png}: nothing coloured in the picture"
    return xs.min(), ys.min(), xs.max() + 1, ys.max() + 1, a.shape[1], a.shape[0]


@pytest.mark.parametrize("name", SHIPPED)
def test_run_still_is_framed_on_the_objects(tmp_path, name):
    from tcement.render import rendering_available

    ok, why = rendering_available()
    if not ok:
        pytest.skip(why)
    quiet = name != "wall_lego"  # one run shows its summary line, the others are --quiet
    out_dir = tmp_path / "out"
    rc, out, err = tcement("run", ROOT / "configs" / f"{name}.yaml", "--frame", "0.04", "--out", out_dir,
                           "--set", "output.resolution=[320,180]", "--set", "output.plots=false",
                           *(["--quiet"] if quiet else []))
    assert rc == 0, err
    assert "[Taichi]" not in out
    if quiet:
        assert out == ""
    else:
        assert out.splitlines() == [out.strip()] and out.startswith(f"{name}: ") and "outputs in" in out
    x0, y0, x1, y1, w, h = coloured_box(out_dir / "still_0.040.png")
    assert (x1 - x0) >= 0.5 * w or (y1 - y0) >= 0.5 * h, (name, (x0, y0, x1, y1), (w, h))
    assert x0 > 0 and y0 > 0 and x1 < w and y1 < h, (name, "an object is cut by the frame", (x0, y0, x1, y1))
