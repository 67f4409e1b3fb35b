"""Metrics plots: energy and fracture PNGs from a table (rows or CSV)."""

import csv

import numpy as np
import pytest

from tcement.plots import metrics_columns, plot_metrics

PNG = b"\x89PNG\r\n\x1a\n"


def rows(n=50):
    t = np.linspace(0.0, 1.0, n)
    return [{"t": float(x), "kinetic": float(np.sin(6 * x) ** 2), "potential": float(np.cos(6 * x) ** 2),
             "broken_links": int(20 * x), "fragments": 1 + int(x > 0.5)} for x in t]


def test_plots_from_rows_and_csv(tmp_path):
    out = plot_metrics(rows(), tmp_path / "a")
    for key in ("energy", "fracture"):
        p = out[key]
        assert p == tmp_path / "a" / "plots" / f"{key}.png"
        data = p.read_bytes()
        assert data[:8] == PNG and len(data) > 5000
    path = tmp_path / "metrics.csv"
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows()[0]))
        w.writeheader()
        w.writerows(rows())
    out = plot_metrics(path, tmp_path / "b")
    assert out["energy"].stat().st_size > 5000 and out["fracture"].stat().st_size > 5000
    assert sorted(p.name for p in (tmp_path / "b" / "plots").iterdir()) == ["energy.png", "fracture.png"]


def test_plots_draw_the_table_series(tmp_path, monkeypatch):
    """The figures hold the table's own series: read back from the matplotlib lines (the figures
    are caught on their way to ``_save``)."""
    from tcement import plots

    figs = []
    real_save = plots._save

    def keep(fig, path):
        figs.append(fig)
        return real_save(fig, path)

    monkeypatch.setattr(plots, "_save", keep)
    table = rows(40)
    plot_metrics(table, tmp_path, title="demo")
    energy, fracture = figs
    t = np.array([r["t"] for r in table])
    col = {k: np.array([r[k] for r in table], dtype=float) for k in table[0]}
    lines = {ln.get_label(): ln for ln in energy.axes[0].get_lines()}
    assert set(lines) == {"kinetic", "potential", "total"}
    for name, want in (("kinetic", col["kinetic"]), ("potential", col["potential"]),
                       ("total", col["kinetic"] + col["potential"])):
        x, y = lines[name].get_data()
        np.testing.assert_array_equal(x, t)
        np.testing.assert_allclose(y, want, rtol=1e-15)
    assert energy.axes[0].get_title(loc="right") == "Energies - demo" and "J" in energy.axes[0].get_ylabel()
    ax, ax2 = fracture.axes
    (broken,), (frags,) = ax.get_lines(), ax2.get_lines()
    assert broken.get_label() == "broken cement links" and frags.get_label() == "fragments"
    np.testing.assert_array_equal(broken.get_data()[1], col["broken_links"])
    np.testing.assert_array_equal(frags.get_data()[1], col["fragments"])
    assert broken.get_drawstyle() == "steps-post"  # counts change at the frame they are seen
    assert ax2.get_ylim()[1] > col["fragments"].max()  # the highest count is inside the plot


def test_metrics_table_errors(tmp_path):
    with pytest.raises(ValueError, match="fragments"):
        metrics_columns([{"t": 0, "kinetic": 0, "potential": 0, "broken_links": 0}])
    with pytest.raises(ValueError, match="empty"):
        metrics_columns([])
    with pytest.raises(FileNotFoundError):
        plot_metrics(tmp_path / "missing.csv", tmp_path)
    c = metrics_columns(rows(3))
    np.testing.assert_allclose(c["total"], c["kinetic"] + c["potential"])


def test_a_helper_process_draws_the_same_plots_and_reports_its_failure(tmp_path):
    """``tcement run``'s plot helper (imports matplotlib while the run steps): the same PNG bytes
    as drawing in-process; a failure comes back as one line (the run then draws them itself)."""
    from tcement.run.plotter import BackgroundPlots

    plot_metrics(rows(), tmp_path / "here", title="demo")
    helper = BackgroundPlots.start()
    assert helper is not None and helper.send(rows(), tmp_path / "there", "demo")
    assert helper.wait() is None
    for name in ("energy.png", "fracture.png"):
        assert (tmp_path / "there" / "plots" / name).read_bytes() == (tmp_path / "here" / "plots" / name).read_bytes()
    bad = BackgroundPlots.start()
    assert bad.send([{"t": 0.0}, {"t": 1.0}], tmp_path / "bad", "demo")  # no energy columns
    why = bad.wait()
    assert why is not None and "lacks column" in why and "\n" not in why
    idle = BackgroundPlots.start()
    idle.cancel()  # a run that needs no plots stops its helper
    assert idle.proc.poll() is not None


def test_the_plot_helpers_forked_drawing_writes_the_same_files(tmp_path, monkeypatch):
    """parallel=True (the plot helper's way: the fracture plot drawn by a forked copy) writes
    the bytes of the plain drawing; when the copy fails, the figure is drawn here after all."""
    from tcement import plots

    import json
    import subprocess
    import sys

    plain = plot_metrics(rows(), tmp_path / "plain", title="demo")
    # in a process of its own, as the helper is (this one may run other threads, which stop a fork)
    script = ("import json, sys\nfrom tcement import plots\npids = []\nfork = plots._fork\n"
              "plots._fork = lambda: pids.append(fork()) or pids[-1]\n"
              "job = json.load(sys.stdin)\nplots.plot_metrics(job['rows'], job['out'], title='demo', parallel=True)\n"
              "print(json.dumps(pids))\n")
    p = subprocess.run([sys.executable, "-c", script], input=json.dumps({"rows": rows(), "out": str(tmp_path / "forked")}),
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    pids = json.loads(p.stdout.strip().splitlines()[-1])
    assert len(pids) == 1 and pids[0] > 0  # it forked
    for key in ("energy", "fracture"):
        assert (tmp_path / "forked" / "plots" / f"{key}.png").read_bytes() == plain[key].read_bytes()
    monkeypatch.setattr(plots, "_fork", lambda: 2 ** 22 + 12345)  # a copy that is not there (its wait fails)
    again = plot_metrics(rows(), tmp_path / "again", title="demo", parallel=True)
    assert again["fracture"].read_bytes() == plain["fracture"].read_bytes()


def test_a_forked_copy_that_hangs_is_killed_and_its_figure_drawn_here(tmp_path, monkeypatch):
    import os
    import time

    from tcement import plots

    def hanging():
        pid = os.fork()
        if pid == 0:  # a copy that never draws
            time.sleep(60)
            os._exit(0)
        return pid

    monkeypatch.setattr(plots, "_fork", hanging)
    monkeypatch.setattr(plots, "COPY_WAIT_S", 0.5)
    out = plot_metrics(rows(), tmp_path / "hung", title="demo", parallel=True)
    assert out["fracture"].read_bytes()[:8] == PNG
