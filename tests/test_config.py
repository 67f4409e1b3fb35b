"""Config schema, loading, --set overrides and one-line errors (no kernel is compiled here)."""

from pathlib import Path

import pytest
import yaml

import tcement as tc
from tcement import config as C
from tcement import scenes as S

ROOT = Path(__file__).resolve().parents[1]
# scene configs only: configs/sweep_*.yaml are parameter studies for `tcement sweep` (base + vary)
CONFIGS = [p for p in sorted((ROOT / "configs").glob("*.yaml")) if "vary" not in (yaml.safe_load(p.read_text()) or {})]
MINIMAL = "scene:\n  blocks:\n    - atom: {type: cube}\n"


def write(tmp_path, text, name="scene.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_five_configs_exist_and_validate():
    names = {p.stem for p in CONFIGS}
    assert {"column_resists", "column_breaks_in_three", "column_shatters", "wall_hexa", "wall_lego"} <= names
    for p in CONFIGS:
        cfg = tc.load_config(p)
        assert cfg.name == p.stem
        assert cfg.description
        assert p.read_text().lstrip().startswith("# Reproduces"), f"{p.name} must say what it reproduces"
        assert cfg.simulation.dt <= S.stability_bound(cfg)


def test_defaults_make_a_small_config_work(tmp_path):
    cfg = tc.load_config(write(tmp_path, MINIMAL))
    assert cfg.name == "scene"
    assert cfg.output.fps == 25 and tuple(cfg.output.resolution) == (1280, 720)
    assert cfg.simulation.precision == "f32" and cfg.simulation.arch == "cpu" and cfg.simulation.seed == 0
    assert cfg.simulation.dt > 0 and cfg.simulation.duration > 0
    b, info = S.populate(cfg)
    assert b.mass_count == 8 + 1  # the cube and the ground mass


def test_every_field_has_a_description_with_a_unit_or_a_meaning():
    def walk(model, seen):
        if model in seen:
            return
        seen.add(model)
        for name, f in model.model_fields.items():
            assert f.description, f"{model.__name__}.{name} has no description"
            for a in getattr(f.annotation, "__args__", ()) + (f.annotation,):
                if isinstance(a, type) and issubclass(a, C._Spec):
                    walk(a, seen)
    walk(C.Config, set())
    # numbers name their unit
    for model, name, unit in [(C.SimulationSpec, "dt", "s"), (C.AtomSpec, "mass", "kg"),
                              (C.AtomSpec, "stiffness", "N/m"), (C.PendulumSpec, "angle", "degrees"),
                              (C.OutputSpec, "resolution", "pixels"), (C.GroundSpec, "damping", "N*s/m")]:
        assert unit in model.model_fields[name].description


def test_script_key_names():
    """The key paths scripts use read back what the YAML file says (or the documented default
    where the file leaves the key out), and ``--set`` on the same path changes that attribute."""
    import yaml

    raw = yaml.safe_load(CONFIGS[0].read_text())
    defaults = {"simulation.precision": "f32", "simulation.arch": "cpu", "simulation.seed": 0,
                "output.fps": 25, "output.resolution": [1280, 720]}
    cfg = tc.load_config(CONFIGS[0])
    paths = ["simulation.dt", "simulation.duration", "simulation.precision", "simulation.arch",
             "simulation.seed", "output.fps", "output.resolution"]
    for path in paths:
        section, key = path.split(".")
        obj = getattr(getattr(cfg, section), key)
        want = raw.get(section, {}).get(key, defaults.get(path))
        assert want is not None, path  # dt and duration are in every shipped config
        got = list(obj) if isinstance(obj, (list, tuple)) else obj
        assert got == want, (path, got, want)
    over = tc.load_config(CONFIGS[0], ["simulation.seed=7", "output.fps=50", "simulation.precision=f64"])
    assert (over.simulation.seed, over.output.fps, over.simulation.precision) == (7, 50, "f64")


def test_overrides_are_yaml_scalars_and_flow_lists(tmp_path):
    p = write(tmp_path, MINIMAL)
    cfg = tc.load_config(p, ["simulation.duration=0.5", "simulation.dt=5e-5", "output.resolution=[640, 360]",
                             "simulation.precision=f64", "scene.blocks.0.atom.mass=0.02",
                             "environment.friction={static: 0.7, kinetic: 0.6}"])
    assert cfg.simulation.duration == 0.5 and cfg.simulation.dt == 5e-5
    assert tuple(cfg.output.resolution) == (640, 360)
    assert cfg.simulation.precision == "f64"
    assert cfg.scene.blocks[0].atom.mass == 0.02
    assert cfg.environment.friction.static == 0.7


@pytest.mark.parametrize("text,overrides,needles", [
    (MINIMAL + "simulation:\n  dtt: 1e-4\n", [], [":5:", "simulation.dtt", "unknown key", "allowed keys", "dt"]),
    (MINIMAL + "simulation:\n  dt: fast\n", [], [":5:", "simulation.dt", "'fast'", "time step"]),
    (MINIMAL + "simulation:\n  dt: true\n", [], ["simulation.dt", "True"]),
    ("scene:\n  blocks:\n    - atom: {type: cube, mass: -1}\n", [], [":3:", "scene.blocks[0].atom.mass", "-1",
                                                                           "greater than 0", "kg"]),
    ("scene:\n  blocks:\n    - atom: {type: dodecahedron}\n", [], ["scene.blocks[0].atom.type", "'cube'"]),
    (MINIMAL, ["output.fps=-3"], ["yaml: --set output.fps=-3: ", "greater than 0"]),
    (MINIMAL, ["simulation.precision=f16"], ["simulation.precision", "'f32'", "'f64'"]),
    (MINIMAL + "cement:\n  peak_ratio: 1.2\n  break_ratio: 1.1\n", [], ["cement", "peak_ratio < break_ratio"]),
    ("scene: {}\n", [], ["scene", "empty"]),
    ("- a\n- b\n", [], ["top level must be a mapping"]),
    (MINIMAL + "simulation: [1, 2\n", [], ["invalid YAML"]),
])
def test_errors_are_one_line_with_file_key_value_and_what_is_allowed(tmp_path, text, overrides, needles):
    p = write(tmp_path, text)
    with pytest.raises(C.ConfigError) as e:
        tc.load_config(p, overrides)
    msg = str(e.value)
    assert "\n" not in msg
    assert str(p) in msg
    for n in needles:
        assert n in msg, (n, msg)


def test_missing_file_and_bad_override_syntax(tmp_path):
    with pytest.raises(C.ConfigError, match="no such file"):
        tc.load_config(tmp_path / "nope.yaml")
    p = write(tmp_path, MINIMAL)
    with pytest.raises(C.ConfigError, match="key.path=value"):
        tc.load_config(p, ["simulation.dt"])
    with pytest.raises(C.ConfigError, match="does not exist"):
        tc.load_config(p, ["scene.blocks.3.atom.mass=1"])


def test_yaml_bombs_and_huge_files_are_refused(tmp_path):
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n"
    for i in range(1, 8):
        bomb += f"{chr(97 + i)}: &{chr(97 + i)} [*{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}, " \
                f"*{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}]\n"
    with pytest.raises(C.ConfigError, match="YAML nodes"):
        tc.load_config(write(tmp_path, bomb, "bomb.yaml"))
    big = write(tmp_path, "# " + "x" * (C.MAX_CONFIG_BYTES + 10) + "\n", "big.yaml")
    with pytest.raises(C.ConfigError, match="bytes"):
        tc.load_config(big)


def test_key_lines_map_paths_to_lines():
    text = "scene:\n  columns:\n    - count: 3\n      yaw: 10\nsimulation:\n  dt: 1e-4\n"
    lines = C.key_lines(text)
    assert lines[("scene", "columns", 0, "yaw")] == 4
    assert lines[("simulation", "dt")] == 6
    assert lines[("simulation", "dt", "<key>")] == 6


def test_scene_level_errors_name_the_key(tmp_path):
    p = write(tmp_path, MINIMAL + "cement:\n  regions:\n    - {groups: [wall9.row0], stiffness: 1}\n")
    cfg = tc.load_config(p)
    with pytest.raises(C.ConfigError) as e:
        b, info = S.populate(cfg)
        S.cement_arguments(cfg, info, b)
    assert "cement.regions[0].groups" in str(e.value) and "wall9.row0" in str(e.value) and "block0" in str(e.value)


def test_dt_over_the_stability_bound_is_a_config_error(tmp_path):
    cfg = tc.load_config(CONFIGS[0], ["simulation.dt=0.01"])
    bound = S.stability_bound(cfg)
    assert bound < 0.01
    with pytest.raises(C.ConfigError) as e:
        tc.build_scene(cfg)
    msg = str(e.value)
    assert "simulation.dt" in msg and "stability bound" in msg and f"{bound:.4g}" in msg


def test_resolved_config_round_trips(tmp_path):
    cfg = tc.load_config(CONFIGS[0], ["simulation.seed=7"])
    text = C.dump_config(cfg, {"tcement_version": tc.__version__, "seed": 7})
    assert text.startswith("# tcement_version:")
    again = tc.load_config(write(tmp_path, text, "resolved.yaml"))
    assert again.model_dump() == {**cfg.model_dump(), "name": cfg.name}
    assert again.simulation.seed == 7


def test_groups_of_the_generators():
    cfg = tc.load_config(ROOT / "configs" / "column_breaks_in_three.yaml")
    b, info = S.populate(cfg)
    assert info.groups["column0"] == info.groups["all"] and len(info.groups["all"]) == 7
    assert len(info.ceiling_atoms) == 1 and info.groups["ceiling"] == info.ceiling_atoms
    assert info.groups["column0.top"] == [info.groups["all"][-1]]
    cfg = tc.load_config(ROOT / "configs" / "wall_lego.yaml")
    b, info = S.populate(cfg)
    assert len(info.groups["wall0.row0"]) == 6 and len(info.foundation_atoms) == 6
    assert len(info.foundation_masses) == 6 * 15  # the bottom face of each lower-row brick
    assert b.fixed()[info.foundation_masses].all()


def test_hex_wall_masses_sit_on_one_lattice():
    import numpy as np
    from scipy.spatial import cKDTree

    cfg = tc.load_config(ROOT / "configs" / "wall_hexa.yaml")
    b, info = S.populate(cfg)
    m = np.isin(b.atom_ids(), info.groups["all"])
    x = b.positions()[m]
    mesh = cfg.scene.walls[0].atom.mesh
    d, _ = cKDTree(x).query(x, k=2)
    assert d[:, 1].min() > 0.999 * mesh  # no two masses closer than one mesh length


SECTIONS = MINIMAL + "simulation:\n  dt: 1.0e-4\n  duration: 0.2\n"


def test_a_key_given_by_set_is_named_as_set_without_a_file_line(tmp_path):
    """The typo is on the command line: no line of the file is named (the file's simulation
    section is at line 4, its dt at line 5)."""
    p = write(tmp_path, SECTIONS)
    with pytest.raises(C.ConfigError) as e:
        tc.load_config(p, ["simulation.durration=0.5"])
    msg = str(e.value)
    assert msg.startswith(f"{p}: --set simulation.durration=0.5: unknown key 'durration'"), msg
    assert msg.endswith("did you mean 'duration'?"), msg
    assert f"{p}:" + "4" not in msg and f"{p}:" + "5" not in msg
    # a bad value by --set for a key the file also has: still the command line, not line 5
    with pytest.raises(C.ConfigError) as e:
        tc.load_config(p, ["simulation.dt=fast"])
    assert str(e.value).startswith(f"{p}: --set simulation.dt=fast: expected a number"), str(e.value)
    # a check made after loading (an unknown group) on a value from --set
    cfg = tc.load_config(p, ["environment.foundations={groups: [nope]}"])
    with pytest.raises(C.ConfigError) as e:
        S.populate(cfg)
    assert str(e.value).startswith(f"{p}: --set environment.foundations={{groups: [nope]}}: "
                                   "environment.foundations.groups: unknown group 'nope'"), str(e.value)


def test_unknown_keys_get_did_you_mean(tmp_path):
    p = write(tmp_path, MINIMAL + "simulation:\n  durration: 0.5\n")
    with pytest.raises(C.ConfigError) as e:
        tc.load_config(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}:5: simulation.durration: unknown key 'durration'; allowed keys: dt, "), msg
    assert msg.endswith("; did you mean 'duration'?"), msg
    p = write(tmp_path, MINIMAL + "simulation:\n  colour: red\n")
    with pytest.raises(C.ConfigError) as e:
        tc.load_config(p)
    assert "did you mean" not in str(e.value)  # nothing close: no guess


def test_a_key_inside_an_anchor_is_reported_at_the_anchor(tmp_path):
    """cement.regions is checked before cement.ceiling, so the first error is the merged copy of
    the typo: it is reported where the anchor writes it (line 5), not at the merge (line 7)."""
    text = (MINIMAL + "cement:\n"
            "  ceiling: &capital {stiffness: 20000, brake_ratio: 1.3}\n"
            "  regions:\n"
            "    - {groups: [block0], <<: *capital}\n")
    p = write(tmp_path, text)
    with pytest.raises(C.ConfigError) as e:
        tc.load_config(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}:5: cement.regions[0].brake_ratio: unknown key 'brake_ratio'"), msg
    assert "did you mean 'break_ratio'?" in msg
    # a key written in the merging mapping itself keeps its own line
    assert C.key_lines(text)[("cement", "regions", 0, "groups", "<key>")] == 7
    lines = C.key_lines(text + "    - <<: [*capital]\n      stiffness: 1\n")
    assert lines[("cement", "regions", 1, "stiffness", "<key>")] == 9
    assert lines[("cement", "regions", 1, "brake_ratio", "<key>")] == 5
