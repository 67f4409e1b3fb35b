"""Smoke test of the benchmark machinery: a tiny work-precision run and a tiny lattice,
written out as bench.json + report.md; checks the schema only, never wall-clock numbers."""

import json

import numpy as np

from tcement.bench import cases as bench_cases
from tcement.bench import cli as bench
from tcement.bench.machine import machine
from tcement.bench.results import merge_and_write

ROW_KEYS = ("case", "masses", "links", "precision", "threads", "dt", "steps_per_s", "link_steps_per_s")
ERROR_KEYS = ("position", "position_rms", "position_all", "energy", "energy_drift", "broken_links",
              "broken_links_ref", "fragments", "fragments_ref")


def test_cli_defaults_to_all():
    assert bench.normalize_argv([]) == ["all"]
    assert bench.normalize_argv(["--quick", "--out", "x"]) == ["all", "--quick", "--out", "x"]
    assert bench.normalize_argv(["core"]) == ["core"]
    a = bench.build_parser().parse_args(["precision", "--quick", "--seconds", "0.1", "--out", "d"])
    assert a.what == "precision" and a.quick and a.seconds == 0.1 and a.out == "d"
    for sub in ("all", "core", "scaling", "scenes", "pile"):
        assert bench.build_parser().parse_args([sub]).what == sub


def test_lattice_blocks_are_atoms():
    b = bench_cases.lattice_builder((10, 5, 5), collisions=True)
    atoms = b.atom_ids()
    assert len(np.unique(atoms)) == 2 and np.bincount(atoms).tolist() == [125, 125]
    assert b.collisions is not None


def test_work_precision_and_outputs(tmp_path):
    wp = bench_cases.work_precision("elastic", n_dt=2, precisions=("f64",), threads=None, duration=0.005,
                                    n_samples=2, substeps=3)
    rows = wp["rows"]
    ref = [r for r in rows if r["role"] == "reference"]
    meas = [r for r in rows if r["role"] == "measure"]
    assert len(ref) == 1 and len(meas) == 2
    assert meas[0]["dt"] == 2 * meas[1]["dt"] and ref[0]["dt"] == meas[1]["dt"] / 4
    assert meas[0]["dt"] <= meas[0]["stability_dt"]
    for r in meas:
        assert all(k in r["error"] for k in ERROR_KEYS)
        assert np.isfinite(r["error"]["position"]) and r["error"]["position"] >= 0
        assert r["error"]["broken_links"] == r["error"]["broken_links_ref"] == 0
    assert list(wp["order"]) == ["f64"] and len(wp["order"]["f64"]) == 1
    for r in rows:
        r["section"] = "precision"
    lat = bench_cases.lattice_case((4, 4, 5), "f32", threads=None, collisions=False, seconds=0.01)
    lat["section"] = "scaling"
    assert lat["masses"] == 80 and lat["bytes_per_mass"] >= 0
    summary = {"precision": {"elastic": {"order": wp["order"]}}}
    merge_and_write(str(tmp_path), rows + [lat], ["precision", "scaling"], summary, {}, True, machine())
    data = json.loads((tmp_path / "bench.json").read_text())
    for k in ("date", "cpu", "cores", "python", "taichi"):
        assert k in data["machine"]
    assert len(data["rows"]) == len(rows) + 1
    for r in data["rows"]:
        assert all(k in r for k in ROW_KEYS), r
    report = (tmp_path / "report.md").read_text()
    assert "## Targets" in report and "convergence order" in report and "| f64 |" in report
    assert (tmp_path / "work_precision.png").exists() and (tmp_path / "scaling.png").exists()


def test_peers_section_skips_with_one_reason_without_lammps(monkeypatch, capsys):
    import importlib.util

    from tcement.bench import peers as bench_peers

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "lammps" else real(name, *a))
    rows, summary, notes = bench_peers.peers(seconds=0.01, sizes=("small",), repeats=1)
    assert rows == [] and summary == {}
    assert notes == ["skipped: LAMMPS is not installed (pip install -e '.[peers]')"]
    out = capsys.readouterr().out.splitlines()
    assert out == ["  peers skipped: LAMMPS is not installed (pip install -e '.[peers]')"]


def test_report_has_the_peers_links_and_vulkan_sections(tmp_path):
    """The report's "vs LAMMPS", damped-links and Vulkan sections from rows of the shapes the
    sections write (numbers made up: only the layout is checked)."""
    from tcement.bench import report as bench_report

    data = {"machine": {}, "sections": {"peers": {"notes": []}, "links": {"notes": []},
                                         "vulkan": {"notes": ["lavapipe"]}},
            "summary": {"peers": {"small_f32": {"masses": 1600, "tcement": 2e8, "tcement_threads": 1,
                                                "tcement_execution": "serial", "lammps": 1e8, "lammps_threads": 2,
                                                "ratio": 2.0}},
                        "links": {"ratio": 1.5}},
            "rows": [{"section": "links", "case": "links_wall_15603", "masses": 15603, "links": 68964,
                      "threads_setting": None, "execution": "serial", "steps_per_s": 500.0,
                      "link_steps_per_s": 500.0 * 68964},
                     {"section": "vulkan", "case": "vulkan_column", "masses": 419, "steps_per_s": 900.0,
                      "broken_links": 54, "device": "lavapipe"}]}
    text = "\n".join(bench_report._peers_links_vulkan(data))
    assert "## vs LAMMPS" in text and "| small | 1,600 | f32 | 200.0 M | 1 (serial) | 100.0 M | 2 | 2.00x |" in text
    assert "Damped wall / bare lattice: x1.50" in text and "| links_wall_15603 | 15,603 | 68,964 | auto | serial |" in text
    assert "## Vulkan" in text and "| vulkan_column | 419 | 900 | 54 | lavapipe |" in text


def test_report_has_the_whole_runs_section():
    """``bench runs``: each scene's command against its stepping, its split, the targets, and the
    warm worker's cells (numbers made up: only the layout and the verdicts are checked)."""
    from tcement.bench import report as bench_report

    t = {"startup_s": 0.8, "scene_s": 0.05, "compile_s": 0.6, "settle_s": 0.0, "stepping_s": 0.4,
         "measures_s": 0.05, "outputs_s": 0.1, "plots_s": 0.3}
    data = {"summary": {"runs": {
        "column_breaks_in_three": {"command_wall_s": 2.5, "sim_wall_s": 0.45, "fixed_s": 2.05,
                                   "realtime_factor": 2.1, "target_realtime": 2.0, "timings": t},
        "wall_hexa": {"command_wall_s": 4.0, "sim_wall_s": 2.1, "fixed_s": 1.9, "realtime_factor": 1.1,
                      "target_realtime": 1.0, "timings": t}}},
        "rows": [{"section": "runs", "case": "warm_cell", "cell": 1, "value": 1.03, "status": "ok",
                  "cell_wall_s": 1.4, "stepping_s": 0.6, "overhead_s": 0.8}]}
    text = "\n".join(bench_report._runs(data))
    assert "## Whole runs" in text
    assert "| column_breaks_in_three | 2.50 | 0.45 | 2.05 | 2.10 | 0.80 | 0.05 | 0.60 | 0.00 | 0.40 | 0.05 | 0.10 | 0.30 | FAIL |" in text
    assert "| wall_hexa | 4.00 | 2.10 | 1.90 | 1.10 |" in text and text.count("PASS") == 1
    assert "| 1 | 1.03 | ok | 1.40 | 0.60 | 0.80 |" in text
    assert bench.build_parser().parse_args(["runs", "--repeats", "2", "--cells", "none"]).cells == "none"


def test_precision_hard_cases_rows_and_report(tmp_path):
    """`bench precision`'s hard cases: one row per case detail with f32's error beside f64's (0
    against itself), and their table in the report."""
    from tcement.accuracy import HEIGHTS, hard_cases

    rows = hard_cases(precisions=("f32", "f64"), steps=(1e-4,), cases=("fall", "oscillator"))
    falls = [r for r in rows if r["case"] == "fall"]
    assert len(falls) == 2 * len(HEIGHTS)
    assert all(abs(r["error"]) < 5e-3 for r in rows if r["precision"] == "f32")
    assert all(r["error"] == 0.0 for r in rows if r["precision"] == "f64")
    for r in rows:
        r.update(section="precision", scene="hard", role="hard")
    merge_and_write(str(tmp_path), rows, ["precision"], {}, {}, True, machine())
    report = (tmp_path / "report.md").read_text()
    assert "### hard: f32 against f64" in report and "1 mm at 10 m" in report and "from 10 m" in report
