"""``tc.run_scene`` (a scene built in Python through the run loop of ``tcement run``), the camera
that keeps every visible mass of every frame in the picture, slow motion, visible masses."""

import json

import numpy as np
import pytest

import tcement as tc
from tcement.builder import rotation_matrix
from tcement.cli import main, summary_line
from tcement.config import ConfigError
from tcement.render import rendering_available
from tcement.render.camera import Camera, auto_camera, project
from tcement.render.framing import GROUND_MARGIN
from tcement.run import RUN_DEPENDENT_KEYS

RENDER, WHY = rendering_available()
W, H = 160, 120

PAIR = """name: pair
scene:
  blocks:
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.0, 0.0, 0.05]
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.0, 0.0, 0.09]
cement: {stiffness: 3000, damping: 0.2, contact_distance: 0.021}
simulation: {dt: 2.0e-4, duration: 0.2, threads: 1}
output: {resolution: [160, 120]}
"""


def cube():
    return tc.atoms.cube(mesh=0.02, mass=0.01, stiffness=2000, damping=0.5, prestress=0.01)


def pair_builder():
    """PAIR built in Python with the calls tcement.scenes makes for it (the config's defaults)."""
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=1e-4)
    b.add_atom(cube(), position=(0.0, 0.0, 0.05))
    b.add_atom(cube(), position=(0.0, 0.0, 0.09))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=5000.0, threshold=0.02, damping=0.2), radius=0.01)
    b.add_ground(height=0.0, stiffness=2.0e4, damping=2.0)
    b.cement(tc.Cement(stiffness=3000.0, damping=0.2), contact_distance=0.021)
    return b


def files(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_run_scene_writes_what_tcement_run_writes(tmp_path, capsys):
    """The same scene from a config (`tcement run`) and from a builder (`tc.run_scene`): the same
    files, the same final state bit for bit, the same metrics, breaks and frames."""
    cfg = tmp_path / "pair.yaml"
    cfg.write_text(PAIR)
    a, b = tmp_path / "config", tmp_path / "python"
    assert main(["run", str(cfg), "--out", str(a), "--color-by", "fragment"] + ([] if RENDER else ["--no-video"])) == 0
    line = capsys.readouterr().out.strip()
    s = tc.run_scene(pair_builder(), out=b, duration=0.2, dt=2e-4, name="pair", resolution=(W, H), threads=1,
                     color_by="fragment", render=RENDER)
    assert files(a) == files(b)
    for must in ("metrics.csv", "summary.json", "breaks.csv", "config.resolved.yaml", "state_final.npz",
                 "plots/energy.png"):
        assert must in files(b), must
    if RENDER:
        assert "pair.mp4" in files(b) and "frames/frame_00005.png" in files(b)
    with np.load(a / "state_final.npz") as za, np.load(b / "state_final.npz") as zb:
        assert sorted(za.files) == sorted(zb.files)
        for k in za.files:
            assert za[k].dtype == zb[k].dtype and np.array_equal(za[k], zb[k]), k
    for name in ("metrics.csv", "breaks.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    if RENDER:
        import imageio.v3 as iio

        for k in range(6):
            f = f"frames/frame_{k:05d}.png"
            assert np.array_equal(iio.imread(a / f), iio.imread(b / f)), f
    sa, sb = json.loads((a / "summary.json").read_text()), json.loads((b / "summary.json").read_text())
    assert set(s) - set(sb) == {"out_dir"}
    for k in set(sa) | set(sb):
        if k not in RUN_DEPENDENT_KEYS and k != "config":
            assert sa.get(k) == sb.get(k), k
    assert sb["config"] == "tcement.run_scene" and s["fragments_final"] == sa["fragments_final"]
    assert "scene: built in Python" in (b / "config.resolved.yaml").read_text()
    # the summary line: stepping apart from the time in all; singular and plural right
    assert line.startswith(f"pair: 6 frames, 1000 steps, {sa['stepping']['time_s']:.1f} s stepping (")
    assert f", {sa['wall_time_s']:.1f} s in all; " in line and line.endswith(f"outputs in {a}")
    assert sa["stepping"]["steps"] == 1000 and 0 < sa["stepping"]["time_s"] <= sa["sim_wall_s"] <= sa["wall_time_s"]
    assert sa["stepping"]["steps_per_s"] == pytest.approx(1000 / sa["stepping"]["time_s"])  # the rate: stepping only


def test_summary_line_counts():
    s = {"name": "x", "frames": 1, "stepping": {"steps": 5200, "time_s": 0.83, "steps_per_s": 6259.3},
         "execution": {"mode": "serial"}, "wall_time_s": 7.62, "broken_links": 1, "fragments_final": 1, "out_dir": "o"}
    assert summary_line(s) == ("x: 1 frame, 5200 steps, 0.8 s stepping (6,259 steps/s, serial), 7.6 s in all; "
                               "1 broken cement link, 1 fragment; outputs in o")
    s.update(frames=24, broken_links=54, fragments_final=3)
    assert "x: 24 frames," in summary_line(s) and "; 54 broken cement links, 3 fragments; outputs" in summary_line(s)
    s.update(fps=100.0, playback_fps=25.0, slow_motion=4.0)  # slow motion: the line says the factor
    assert summary_line(s).endswith("3 fragments; video 4x slower (100 fps played at 25); outputs in o")
    s.update(fps=25.0, playback_fps=25.0, slow_motion=1.0)
    assert "video" not in summary_line(s)


def tower(n=6, tilt=0.35):
    """n cubes cemented in a column (one mesh apart: their masses' contact spheres touch) tilted by
    ``tilt`` rad about y, its lowest corner on the ground (no friction): it tips over along +x."""
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=1e-4)
    R = rotation_matrix((0.0, tilt, 0.0))
    low = min(float((R @ p)[2]) for p in cube().positions)
    for k in range(n):
        b.add_atom(cube(), position=R @ np.array([0.0, 0.0, 0.04 * k]) + [0.0, 0.0, 0.0101 - low], rotation=R)
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=5000.0, threshold=0.02, damping=0.2), radius=0.01)
    b.add_ground(height=0.0, stiffness=2.0e4, damping=2.0)
    b.cement(tc.Cement(stiffness=5000.0, damping=0.2, peak_ratio=1.05, break_ratio=1.3, free_ratio=1.35),
             contact_distance=0.021)
    return b


def drop(height=0.3):
    """Four cemented cubes (a 2 x 2 slab) released ``height`` m above the ground."""
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=1e-4)
    for i in range(2):
        for j in range(2):
            b.add_atom(cube(), position=(0.04 * i, 0.04 * j, height))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=5000.0, threshold=0.02, damping=0.2), radius=0.01)
    b.add_ground(height=0.0, stiffness=2.0e4, damping=2.0)
    b.cement(tc.Cement(stiffness=5000.0, damping=0.2), contact_distance=0.021)
    return b


def cameras(summary):
    return [Camera(c["position"], c["lookat"], c["up"], c["fov_deg"]) for c in summary["camera"]]


def frames_of(folder):
    import h5py

    with h5py.File(folder / "trajectory.h5", "r") as f:
        return f["frames/positions"][...].astype(np.float64), f["masses/hidden"][...].astype(bool)


def in_picture(cam, pts, w, h):
    px, py, depth = project(pts, cam, w, h)
    return (depth > 0) & (px >= 0) & (px <= w) & (py >= 0) & (py <= h)


def check_framing(out, s):
    """Every visible mass of every frame projects inside the picture with that frame's recorded
    camera, which moves smoothly; the camera of the objects as built (the rule before) loses some."""
    xs, hidden = frames_of(out)
    cams = cameras(s)
    w, h = s["resolution"]
    assert len(cams) == len(xs) == s["frames"]
    for k, (x, cam) in enumerate(zip(xs, cams)):
        assert in_picture(cam, x[~hidden], w, h).all(), f"frame {k}: a mass leaves the picture"
    x0 = xs[0][~hidden]
    built = auto_camera(x0.min(0), x0.max(0), w / h, points=x0, pad=0.01)
    assert not all(in_picture(built, x[~hidden], w, h).all() for x in xs), "the scene does not leave its first view"
    for k, (c0, c1) in enumerate(zip(cams, cams[1:])):
        # no jump between frames: the camera moves no faster than a little more than the masses
        # it keeps in view (its distance grows by up to ~3.5 times what the framed box does)
        step = float(np.linalg.norm(xs[k + 1][~hidden] - xs[k][~hidden], axis=1).max())
        assert abs(c1.distance - c0.distance) <= 0.03 * c0.distance + 4.0 * step, k
        assert np.linalg.norm(c1.lookat - c0.lookat) <= 0.03 * c0.distance + 2.0 * step, k
    assert cams[-1].distance >= cams[0].distance  # it widened
    return xs, hidden, cams


def test_the_camera_keeps_a_tipping_tower_in_the_picture(tmp_path):
    out = tmp_path / "tower"
    s = tc.run_scene(tower(), out=out, duration=0.8, fps=25, trajectory=True, render=False, resolution=(W, H),
                     plots=False)
    assert s["fragments_final"] == 1 and s["main_height_m"] < 0.05  # it lies on the ground, whole
    check_framing(out, s)


def test_the_camera_keeps_a_drop_and_the_ground_under_it_in_the_picture_and_slow_motion(tmp_path):
    """A slab of cubes dropped 30 cm: in the picture from the release to the landing and the
    bounce, with the ground around where it lands. Sampled at 50 fps, played at 10: five times slower, the MP4
    lasting frames / 10 s. run_scene of a finalized Simulation leaves it open."""
    b = drop()
    sim = b.finalize(dt=0.5 * b.max_stable_dt(), threads=1)
    out = tmp_path / "drop"
    s = tc.run_scene(sim, out=out, duration=0.4, fps=50, playback_fps=10, trajectory=True, frames=False,
                     resolution=(W, H), plots=False, render=RENDER)
    assert s["slow_motion"] == 5.0 and s["playback_fps"] == 10.0 and s["frames"] > 20
    xs, hidden, cams = check_framing(out, s)
    # the ground around the slab where it lands is in that frame's picture too
    k = int(np.argmin([x[~hidden][:, 2].min() for x in xs]))
    land = xs[k][~hidden]
    assert land[:, 2].min() < 0.03 and k < len(xs) - 1  # at the ground (frames may miss the touch; it bounces)
    size = float(np.linalg.norm(xs[0][~hidden].max(0) - xs[0][~hidden].min(0)))
    m = GROUND_MARGIN * size * 0.99
    lo, hi = land.min(0), land.max(0)
    patch = np.array([[x, y, 0.0] for x in (lo[0] - m, hi[0] + m) for y in (lo[1] - m, hi[1] + m)])
    assert in_picture(cams[k], patch, W, H).all()
    if RENDER:
        import imageio.v2 as iio2

        r = iio2.get_reader(out / "scene.mp4")
        n, fps = sum(1 for _ in r), r.get_meta_data()["fps"]
        r.close()
        assert n == s["frames"] and fps == pytest.approx(10.0)
        assert n / fps == pytest.approx(s["frames"] / s["playback_fps"])
    # the Simulation stays open; its visible masses leave out the ground's, 1 m under its plane
    x = sim.positions()
    vis = sim.positions(visible_only=True)
    assert len(x) == b.mass_count and len(vis) == b.mass_count - 1 == len(sim.visible_masses())
    assert x[:, 2].min() == pytest.approx(-1.0) and vis[:, 2].min() > 0.0
    assert np.array_equal(vis, x[sim.visible_masses()])
    assert np.allclose(sim.velocities(visible_only=True), sim.velocities()[sim.visible_masses()])
    sim.close()


def test_run_scene_refuses_bad_arguments(tmp_path):
    b = pair_builder()
    for kw, start in ((dict(fps=-1), "tcement.run_scene: fps=-1: "), (dict(color_by="mass"), "tcement.run_scene: "
                      "color_by='mass': "), (dict(resolution=(8, 8)), "tcement.run_scene: resolution=(8, 8): width")):
        with pytest.raises(ConfigError) as e:
            tc.run_scene(b, out=tmp_path / "x", **kw)
        assert str(e.value).startswith(start), str(e.value)
    with pytest.raises(TypeError, match="SceneBuilder"):
        tc.run_scene("pair.yaml", out=tmp_path / "x")
    assert not (tmp_path / "x").exists()
    (tmp_path / "y").mkdir()
    (tmp_path / "y" / "summary.json").write_text("{}")
    with pytest.raises(tc.run.OutputExists):
        tc.run_scene(b, out=tmp_path / "y", duration=0.0, dt=2e-4)


PENDULUM = """name: hit
scene:
  columns:
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      count: 3
      position: [0.0, 0.0, 0.02]
      ceiling: true
cement: {stiffness: 3000, damping: 0.2, contact_distance: 0.021}
environment:
  pendulum: {pivot: [-0.05, 0.0, 0.45], length: 0.3, bob_mass: 1.0, bob_radius: 0.02, angle: 30, direction: x}
  foundations: {groups: [column0.atom0], anchor: bottom}
simulation: {dt: 2.0e-4, duration: 0.1, threads: 1}
"""


def test_the_scene_facts_of_a_builder_are_those_a_config_records(tmp_path):
    """The measures' scene facts read from a builder (run_scene's) equal those the config's scene
    generator records for the same scene: the pendulum (pivot, bob, its release point bit for bit,
    its radius), the foundations, the ceiling, the ground, the contact radius, the atoms."""
    from tcement.config import load_config
    from tcement.run.scene import scene_info
    from tcement.scenes import build_scene

    p = tmp_path / "hit.yaml"
    p.write_text(PENDULUM)
    sim = build_scene(load_config(p))
    try:
        want, got = sim.scene, scene_info(sim.builder, sim)
        assert want.bob is not None and len(want.foundation_masses) and want.ceiling_atoms
        for f in ("pivot", "bob", "bob_release", "bob_radius", "foundation_masses", "foundation_atoms",
                  "ceiling_atoms", "contact_radius", "ground_height", "release_time", "cement_links", "stability_dt"):
            assert np.array_equal(np.asarray(getattr(want, f)), np.asarray(getattr(got, f))), f
        assert sorted(want.groups["all"]) == sorted(got.groups["all"])
    finally:
        sim.close()


def test_colour_modes_in_configs_and_on_the_command_line(tmp_path, capsys):
    """output.color_by reaches the renderer's arguments (default: fragment colours in the solid
    style, atom colours in lines); --color-by is written into the run's config; a wrong mode is one
    line naming the key, with a "did you mean"."""
    import yaml

    from tcement.config import load_config
    from tcement.run.rendering import picture_of

    cfg = tmp_path / "pair.yaml"
    cfg.write_text(PAIR)
    assert picture_of(load_config(cfg))["color_by"] == "atom"
    assert picture_of(load_config(cfg, ["output.style=solid"]))["color_by"] == "fragment"
    for mode in ("atom", "cement_zone", "speed", "stretch"):
        assert picture_of(load_config(cfg, ["output.style=solid", f"output.color_by={mode}"]))["color_by"] == mode
    with pytest.raises(ConfigError, match=r"color_by.*did you mean 'fragment'"):
        load_config(cfg, ["output.color_by=fragments"])
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "--no-video", "--quiet", "--color-by", "speed",
                 "--set", "simulation.duration=0.0"]) == 0
    assert yaml.safe_load((out / "config.resolved.yaml").read_text())["output"]["color_by"] == "speed"
    capsys.readouterr()
    assert main(["run", str(cfg), "--out", str(tmp_path / "bad"), "--color-by", "mass"]) == 2
    assert "--color-by" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_a_fixed_camera_wins_and_a_given_direction_is_kept(tmp_path):
    """output.camera with a position (or a Camera) is the camera of every frame; with only a
    direction, every frame looks along it (the rule moves the camera's distance and centre only)."""
    fixed = {"position": [0.5, -0.6, 0.3], "lookat": [0.0, 0.0, 0.05], "up": [0.0, 0.0, 1.0], "fov": 40.0}
    for k, cam in enumerate((fixed, Camera(fixed["position"], fixed["lookat"], fixed["up"], fixed["fov"]))):
        s = tc.run_scene(drop(0.1), out=tmp_path / f"fixed{k}", duration=0.2, fps=25, render=False, plots=False,
                         resolution=(W, H), camera=cam)
        want = {"position": fixed["position"], "lookat": fixed["lookat"], "up": fixed["up"], "fov_deg": 40.0}
        assert len(s["camera"]) == s["frames"] > 5 and all(c == want for c in s["camera"]), s["camera"][-1]
    d = np.array([1.0, -0.5, 0.4])
    s = tc.run_scene(drop(0.1), out=tmp_path / "direction", duration=0.2, fps=25, render=False, plots=False,
                     resolution=(W, H), camera={"direction": d.tolist(), "fov": 30})
    for c in s["camera"]:
        view = np.subtract(c["position"], c["lookat"])
        assert np.allclose(view / np.linalg.norm(view), d / np.linalg.norm(d)) and c["fov_deg"] == 30.0
    assert len({tuple(c["position"]) for c in s["camera"]}) > 1  # it moved with the drop
