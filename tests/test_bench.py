"""Smoke test of the benchmark machinery (issue 8): a tiny work-precision run and a tiny lattice,
written out as bench.json + report.md; checks the schema only, never wall-clock numbers."""

import json

import numpy as np

from tcement import bench, bench_cases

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
    bench.merge_and_write(str(tmp_path), rows + [lat], ["precision", "scaling"], summary, {}, True,
                          bench.machine())
    data = json.loads((tmp_path / "bench.json").read_text())
    for k in ("date", "cpu", "cores", "python", "taichi"):
        assert k in data["machine"]
    assert len(data["rows"]) == len(rows) + 1
    for r in data["rows"]:
        assert all(k in r for k in ROW_KEYS), r
    report = (tmp_path / "report.md").read_text()
    assert "## Targets" in report and "convergence order" in report and "| f64 |" in report
    assert (tmp_path / "work_precision.png").exists() and (tmp_path / "scaling.png").exists()
