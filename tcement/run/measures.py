"""The per-frame measures of a run, declared once: the columns of ``metrics.csv``, in order, each
with its unit and meaning. :class:`tcement.run.outcome.Tracker` computes a row of exactly these
keys each frame; writing a row with any other key fails (``run/outputs.py`` ``_csv_text``), and
``tests/test_outcome.py`` checks a measured row against this declaration."""

from __future__ import annotations

from typing import NamedTuple


class Measure(NamedTuple):
    """One column of metrics.csv: its name, unit ("" for counts and flags) and meaning."""

    name: str
    unit: str
    meaning: str


MEASURES = (
    Measure("frame", "", "frame number, 0 at the release"),
    Measure("t", "s", "time since the release"),
    Measure("kinetic", "J", "kinetic energy of every mass"),
    Measure("potential", "J", "potential energy: links, gravity, ground, foundations, contacts"),
    Measure("total", "J", "kinetic + potential"),
    Measure("broken_links", "", "cement links broken so far"),
    Measure("fragments", "", "pieces held together by intact cement (support atoms excluded)"),
    Measure("attached_atoms", "", "atoms still joined by cement to a support (ground, foundations)"),
    Measure("grounded_fragments", "", "fragments touching the ground"),
    Measure("airborne_fragments", "", "fragments neither touching the ground nor attached to a support"),
    Measure("max_speed", "m/s", "largest speed of a mass of the objects"),
    Measure("bob_contact", "", "1 while the pendulum's bob touches an atom"),
    Measure("main_fragment_atoms", "", "atoms of the largest fragment"),
    Measure("main_yaw_deg", "deg", "best-fit rotation about z of the largest fragment since the release"),
    Measure("main_slide_m", "m", "horizontal shift of the largest fragment's centre since the release"),
    Measure("main_height_m", "m", "height (z extent) of the largest fragment"),
    Measure("foundation_displacement_m", "m", "largest displacement of a foundation mass since the release"),
    Measure("max_damage", "", "largest fatigue damage of a cement link, 0 to 1"),
    Measure("mean_damage", "", "mean fatigue damage over the cement links, 0 to 1"),
)

#: The columns of metrics.csv, in order.
METRIC_COLUMNS = [m.name for m in MEASURES]
assert len(set(METRIC_COLUMNS)) == len(METRIC_COLUMNS), "a measure declared twice"
