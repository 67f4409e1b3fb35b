"""tcement/run/outcome.py Tracker (the per-frame measures of a run) and the metrics.csv writer:
every measure has a column, and a key without one is refused instead of dropped."""

import csv
import io

import numpy as np
import pytest

import tcement as tc
from tcement.run.outcome import METRIC_COLUMNS, Tracker
from tcement.run.outputs import _csv_text


def test_a_metrics_row_with_an_unknown_key_is_refused():
    row = {c: 0 for c in METRIC_COLUMNS}
    text = _csv_text([row], METRIC_COLUMNS)
    assert next(csv.reader(io.StringIO(text))) == METRIC_COLUMNS
    with pytest.raises(ValueError, match="max_cement_strain"):
        _csv_text([row, dict(row, max_cement_strain=0.1)], METRIC_COLUMNS)


def test_tracker_counts_breaks_and_fragments_and_fills_every_column():
    # two dumbbell atoms cemented end to end, flying apart along x
    b = tc.SceneBuilder()
    a0 = b.add_masses([[0.0, 0, 0], [0.1, 0, 0]], 1.0, velocities=[[-0.6, 0, 0]] * 2, atom=0)
    a1 = b.add_masses([[0.2, 0, 0], [0.3, 0, 0]], 1.0, velocities=[[0.6, 0, 0]] * 2, atom=1)
    b.add_link(a0[0], a0[1], tc.ViscoElastic(stiffness=1e4))
    b.add_link(a1[0], a1[1], tc.ViscoElastic(stiffness=1e4))
    b.cement(tc.Cement(stiffness=1e3), contact_distance=0.11)
    sim = b.finalize(dt=1e-4, precision="f64", threads=1)
    tr = Tracker(sim)
    first = tr.measure(0)
    assert list(first) == METRIC_COLUMNS
    assert (first["fragments"], first["broken_links"], first["main_fragment_atoms"]) == (1, 0, 2)
    assert first["max_speed"] == pytest.approx(0.6, rel=1e-9)
    assert first["kinetic"] == pytest.approx(0.5 * 4 * 0.6 ** 2, rel=1e-9)
    sim.step(400)
    last = tr.measure(1)
    assert (last["fragments"], last["broken_links"], last["main_fragment_atoms"]) == (2, 1, 1)
    assert last["t"] == pytest.approx(0.04)
    # per atom, per frame: fragment labels (one fragment, then one each)
    np.testing.assert_array_equal(tr.labels[0], [0, 0])
    assert sorted(tr.labels[1].tolist()) == [0, 1]
    assert _csv_text([first, last], METRIC_COLUMNS).count("\n") == 3
    sim.close()
