"""The paper's five scenes from the real configs (configs/*.yaml), at their time step and at half of it.

Each run goes through :func:`tcement.run.run` (the code behind ``tcement run``) without rendering;
the hexa wall is shortened by ``--set simulation.duration`` to 0.7 s (its rotation passes 5
degrees at ~0.45 s); the other scenes run their full duration, which the outcome needs. The
numbers measured when these configs were tuned are in each config's header comment.
"""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import tcement as tc
from tcement import scenes as S
from tcement.run import REST_SPEED, run

ROOT = Path(__file__).resolve().parents[1]
CONFIG = {name: ROOT / "configs" / f"{name}.yaml" for name in
          ("column_resists", "column_breaks_in_three", "column_shatters", "wall_hexa", "wall_lego")}
SHORTEN = {"wall_hexa": ["simulation.duration=0.7"]}
_cache: dict = {}


def outcome(name: str, halve: bool, tmp_path_factory) -> tuple[dict, list]:
    """(summary, metrics rows) of one run, cached for the module."""
    key = (name, halve)
    if key not in _cache:
        cfg0 = tc.load_config(CONFIG[name])
        over = list(SHORTEN.get(name, [])) + ["output.plots=false"]
        if halve:
            over.append(f"simulation.dt={cfg0.simulation.dt / 2!r}")
        cfg = tc.load_config(CONFIG[name], over)
        out = tmp_path_factory.mktemp(f"{name}_{'half' if halve else 'dt'}")
        summary = run(cfg, out_dir=out, render=False, progress=False, log=lambda m: None)
        rows = list(csv.DictReader(open(out / "metrics.csv")))
        assert json.loads((out / "summary.json").read_text())["fragments_final"] == summary["fragments_final"]
        _cache[key] = (summary, rows)
    return _cache[key]


HALVES = pytest.mark.parametrize("halve", [False, True], ids=["dt", "dt/2"])


def test_mass_counts_include_ground_and_pendulum():
    counts = {}
    for name in ("wall_hexa", "wall_lego", "column_breaks_in_three"):
        b, info = S.populate(tc.load_config(CONFIG[name]))
        counts[name] = b.mass_count
    assert counts["wall_hexa"] == 1563  # 30 x 52 + ground + pivot + bob
    assert counts["wall_lego"] == 1275  # 24 x 53 + ground + pivot + bob
    assert counts["column_breaks_in_three"] == 8 * 52 + 3  # 7 blocks + the ceiling block


@HALVES
def test_strong_column_resists(halve, tmp_path_factory):
    s, rows = outcome("column_resists", halve, tmp_path_factory)
    assert s["t_impact"] is not None  # the pendulum did hit it
    assert s["fragments_final"] == 1
    assert s["attached_atoms_final"] == 7  # still hanging from the ceiling, whole
    assert s["broken_links"] == 0
    assert max(int(r["fragments"]) for r in rows) == 1


@HALVES
def test_medium_column_breaks_in_three(halve, tmp_path_factory):
    s, rows = outcome("column_breaks_in_three", halve, tmp_path_factory)
    assert s["fragments_after_impact"] == 3
    # every part that came off the ceiling reached the ground, and it is still 3 from then on
    assert s["all_detached_landed"] and s["t_all_landed"] is not None
    detached = [l for l in s["landings"]]
    assert len(detached) == 2 and all(l["reached_ground"] for l in detached)
    after = [int(r["fragments"]) for r in rows if float(r["t"]) >= s["t_all_landed"]]
    assert after and all(f == 3 for f in after)
    assert s["fragments_final"] == 3
    assert s["fragment_sizes_final"] == [3, 3, 1]  # lower part, upper part (on the ceiling), ejected block


@HALVES
def test_weak_column_breaks_in_three_then_further_on_the_ground(halve, tmp_path_factory):
    s, rows = outcome("column_shatters", halve, tmp_path_factory)
    assert s["fragments_after_impact"] == 3
    t_land = s["t_first_landing"]
    assert t_land is not None
    later = [int(r["fragments"]) for r in rows if float(r["t"]) >= t_land]
    assert max(later) > 3
    assert s["fragments_final"] > 3


@HALVES
def test_hexa_wall_slides_and_rotates(halve, tmp_path_factory):
    s, rows = outcome("wall_hexa", halve, tmp_path_factory)
    cfg = tc.load_config(CONFIG["wall_hexa"])
    assert cfg.environment.friction is None and cfg.environment.foundations is None
    assert s["masses"] == 1563
    assert abs(s["main_yaw_deg"]) >= 5.0  # turned about the vertical axis
    assert s["main_slide_m"] >= 0.01  # and slid on the ground
    assert s["main_fragment_atoms"] >= 20  # most of the wall moves as one piece
    assert s["main_height_m"] > 0.9 * s["main_height_release_m"]  # it slid, it did not topple
    main = max(s["landings"], key=lambda l: len(l["atoms"]))
    assert main["on_ground_end"]


@HALVES
def test_lego_wall_foundations_hold_and_fallen_blocks_stop(halve, tmp_path_factory):
    s, rows = outcome("wall_lego", halve, tmp_path_factory)
    assert s["masses"] == 1275
    assert s["foundation_max_displacement_m"] < 0.003  # the lower row stays in place
    landed = [l for l in s["landings"] if l["t_land"] is not None]
    assert landed, "no brick fell"
    end = s["duration"]
    assert len(landed) >= 2  # the pendulum knocked bricks off (two or three in the tuned run)
    for l in landed:
        if l["t_land"] <= end - 1.0:
            assert l["rest_delay"] is not None and l["rest_delay"] <= 1.0, l
            # stopped on the ground and still stopped at the end: every mass under 1 cm/s
            assert l["on_ground_end"] and l["at_rest_end"] and l["speed_end"] < REST_SPEED, l
            assert l["t_land"] < l["t_rest"] <= l["t_land"] + 1.0
        else:  # landed less than 1 s before the end: at rest already, or still within its second
            assert l["rest_delay"] is None or l["rest_delay"] <= 1.0, l
