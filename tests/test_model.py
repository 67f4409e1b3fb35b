"""tcement/model.py Model: the link table's type-specific columns are declared once for the
device (``Model.DEVICE_LINK_COLUMNS``), every one of them is uploaded as the table holds it, and
a dynamic column of the table is either one of them or one every link has on its CSR entries."""

import numpy as np

import tcement as tc
from tcement.builder import LinkTable
from tcement.model import Model

#: the columns every link has, which go to its CSR entries (rest, k, z) or the pair lists
COMMON = {"pairs", "type", "rest", "k", "z"}


def test_every_dynamic_column_of_the_link_table_reaches_the_device():
    device = {column for column, _ in Model.DEVICE_LINK_COLUMNS}
    assert set(LinkTable.dynamic_columns()) - COMMON == device


def test_each_device_link_column_holds_the_table_values():
    """A scene with plain links and tiring cement of per-link values: each ``link_<column>``
    field equals the table's column (rounded to the model's precision); a model without cement
    uploads none of them."""
    b = tc.SceneBuilder()
    a = b.add_masses([[0.0, 0, 0], [0.01, 0, 0], [0.02, 0, 0]], 1.0, atom=0)
    c = b.add_masses([[0.031, 0, 0], [0.041, 0, 0]], 1.0, atom=1)
    b.add_link(a[0], a[1], tc.ViscoElastic(stiffness=1e4, damping=1.0))
    b.add_link(c[0], c[1], tc.ViscoElastic(stiffness=2e4, damping=0.5))
    b.add_links([[a[2], c[0]]], tc.Cement(stiffness=1e3, damping=0.1, peak_ratio=1.02,
                                          fatigue=tc.Fatigue(exponent=3.0, endurance=0.1)))
    b.add_links([[a[1], c[1]]], tc.Cement(stiffness=2e3, damping=0.2, peak_ratio=1.025,
                                          fatigue=tc.Fatigue(exponent=4.0, endurance=0.2, hysteresis=0.02)))
    sim = b.finalize(dt=1e-5, precision="f64", threads=1, check_stability=False)
    m, t = sim.model, sim.model.links
    assert m.device_link_columns() == tuple(column for column, _ in Model.DEVICE_LINK_COLUMNS)
    for column in m.device_link_columns():
        values = getattr(t, column)
        assert np.any(values != 0), column  # the scene gives every column values of its own
        np.testing.assert_array_equal(getattr(m, f"link_{column}").to_numpy()[: m.nl], values, err_msg=column)
    sim.close()
    plain = tc.SceneBuilder()
    p = plain.add_masses([[0.0, 0, 0], [0.01, 0, 0]], 1.0)
    plain.add_link(p[0], p[1], tc.ViscoElastic(stiffness=1e4))
    sim = plain.finalize(dt=1e-5, precision="f32", threads=1)
    assert sim.model.device_link_columns() == ()
    sim.close()
