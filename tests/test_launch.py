"""Steps per launch (tcement/launch.py): one default for the builder, the simulation, the solver
and configs; the old name ``substeps`` still works everywhere, with a one-line deprecation note,
and giving both names is refused."""

import warnings

import pytest

import tcement as tc
from tcement import cli
from tcement.config import ConfigError, load_config
from tcement.launch import STEPS_PER_LAUNCH, TcementDeprecationWarning

CONFIG = """\
scene: {blocks: [{atom: {type: cube}}]}
simulation:
  dt: 1.0e-4
  duration: 0.001
  substeps: 4
"""


def _cube():
    b = tc.SceneBuilder()
    b.add_atom(tc.atoms.cube(), position=(0.0, 0.0, 1.0))
    return b


def test_the_old_config_key_still_works_and_warns_with_file_and_line(tmp_path):
    p = tmp_path / "old.yaml"
    p.write_text(CONFIG)
    with pytest.warns(TcementDeprecationWarning, match=rf"{p.name}:5: simulation.substeps is now called "
                                                        r"simulation.steps_per_launch"):
        cfg = load_config(p)
    assert cfg.simulation.steps_per_launch == 4
    # the same through --set, named as the user wrote it
    p.write_text(CONFIG.replace("  substeps: 4\n", ""))
    with pytest.warns(TcementDeprecationWarning, match=r"--set simulation.substeps=6: "):
        cfg = load_config(p, ["simulation.substeps=6"])
    assert cfg.simulation.steps_per_launch == 6
    # a bad value under the old name is reported at its line, as any bad value is
    p.write_text(CONFIG.replace("substeps: 4", "substeps: 0"))
    with pytest.warns(TcementDeprecationWarning), pytest.raises(ConfigError, match=r"old.yaml:5: simulation.steps_per_launch"):
        load_config(p)
    # both names: refused
    p.write_text(CONFIG + "  steps_per_launch: 4\n")
    with pytest.raises(ConfigError, match=r"old name of simulation.steps_per_launch"):
        load_config(p)


def test_the_new_config_key_gives_no_warning_and_one_default(tmp_path):
    p = tmp_path / "new.yaml"
    p.write_text(CONFIG.replace("substeps: 4", "steps_per_launch: 4"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", TcementDeprecationWarning)
        assert load_config(p).simulation.steps_per_launch == 4
        p.write_text(CONFIG.replace("  substeps: 4\n", ""))
        assert load_config(p).simulation.steps_per_launch == STEPS_PER_LAUNCH


def test_the_cli_prints_the_note_on_one_line(tmp_path, capsys):
    p = tmp_path / "old.yaml"
    p.write_text(CONFIG)
    assert cli.main(["validate", str(p)]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "substeps" in line]
    assert err == [f"tcement: warning: {p}:5: simulation.substeps is now called simulation.steps_per_launch "
                   "(time steps fused into one kernel launch); the old name still works for now"]


def test_the_old_keyword_still_works_and_warns_at_the_callers_line():
    b = _cube()
    with pytest.warns(TcementDeprecationWarning, match="SceneBuilder.finalize: 'substeps' is now called") as rec:
        sim = b.finalize(dt=1e-4, precision="f64", substeps=2)
    ours = [w for w in rec if issubclass(w.category, TcementDeprecationWarning)]
    assert len(ours) == 1 and ours[0].filename == __file__  # stacklevel: the note points at the user's call
    assert sim.solver.fused == 2
    with pytest.raises(ValueError, match="not both"):
        b.finalize(dt=1e-4, steps_per_launch=2, substeps=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", TcementDeprecationWarning)
        assert b.finalize(dt=1e-4, precision="f64", steps_per_launch=3).solver.fused == 3
        assert b.finalize(dt=1e-4, precision="f64").solver.fused == STEPS_PER_LAUNCH  # the one default
