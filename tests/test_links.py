"""tcement/links.py: the table of link types (codes, names, parameter classes) that the rest of
the package reads, and the builder's link table built from it."""

import numpy as np
import pytest

import tcement as tc
from tcement import links as L
from tcement.builder import LinkTable


def test_every_link_type_is_declared_once_with_its_code_name_and_parameters():
    assert [t.code for t in L.LINK_TYPES] == list(range(len(L.LINK_TYPES)))
    assert {t.code: t.name for t in L.LINK_TYPES} == L.TYPE_NAMES
    assert len(set(L.TYPE_NAMES.values())) == len(L.LINK_TYPES)
    for t in L.LINK_TYPES:
        assert t.params.type_code == t.code
        assert L.link_type(t.code) is t
        assert "stiffness" in t.parameters
    assert L.link_type(L.CEMENT).params is L.Cement
    assert "break_ratio" in L.link_type(L.CEMENT).parameters
    with pytest.raises(ValueError, match="unknown link type code 99"):
        L.link_type(99)


def _one_link_of_each_type():
    b = tc.SceneBuilder()
    ids = b.add_masses(np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]), 1.0)
    b.add_link(ids[0], ids[1], tc.ViscoElastic(stiffness=10.0, damping=0.1))
    b.add_link(ids[1], ids[2], tc.Buffer(stiffness=10.0, threshold=1.0))
    b.add_link(ids[2], ids[3], tc.ViscoElasticBuffer(stiffness=10.0, threshold=1.0, damping=0.1))
    b.add_link(ids[3], ids[0], tc.Cement(stiffness=10.0))
    return b


def test_the_empty_link_table_has_every_column_with_the_dtype_of_a_filled_one():
    full = _one_link_of_each_type().link_table()
    assert sorted(full.type.tolist()) == [t.code for t in L.LINK_TYPES]
    empty = tc.SceneBuilder().link_table()
    assert empty.count == 0
    assert LinkTable.empty().count == 0
    for name in LinkTable.__dataclass_fields__:
        a, b = getattr(full, name), getattr(empty, name)
        assert b.dtype == a.dtype, name
        assert b.shape == (0,) + a.shape[1:], name
