"""``tc.run_scene``: a scene built in Python run through the same loop as ``tcement run``.

A :class:`tcement.SceneBuilder` (finalized here) or a finalized :class:`tcement.Simulation`
gets every output of a config's run -- ``metrics.csv``, ``summary.json``, ``breaks.csv``,
``config.resolved.yaml`` (the run's settings), ``state_final.npz``, ``plots/``, frames, the MP4
and ``trajectory.h5`` -- so ``tcement export`` works on its folder. The measures that need the
scene's facts (the pendulum's bob, the foundations, the ground, the contact radius) are read
from the builder: :func:`scene_info`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: The keyword arguments of :func:`run_scene` and the config keys they fill.
ARGUMENTS = {"duration": "simulation.duration", "dt": "simulation.dt", "precision": "simulation.precision",
             "arch": "simulation.arch", "threads": "simulation.threads", "steps_per_launch": "simulation.steps_per_launch",
             "execution": "simulation.execution", "check_stability": "simulation.check_stability",
             "fps": "output.fps", "playback_fps": "output.playback_fps", "resolution": "output.resolution",
             "camera": "output.camera", "style": "output.style", "color_by": "output.color_by",
             "frames": "output.frames", "video": "output.video", "plots": "output.plots",
             "trajectory": "output.trajectory", "name": "name", "description": "description"}

SOURCE = "tcement.run_scene"


def _settings_model():
    """The pydantic model of a run's settings without a scene (made once, on first use)."""
    global _Settings
    if _Settings is None:
        from typing import Optional

        from pydantic import field_validator

        from ..config.schema import OutputSpec, SimulationSpec, _f, _Spec, check_name

        class RunSettings(_Spec):
            """The settings of a run of a scene built in Python (the sections of a config but the
            scene, the cement and the environment, which the builder holds)."""

            name: Optional[str] = _f("scene", "run name: output folder renders/<name>/")
            description: str = _f("", "what the scene shows")
            simulation: SimulationSpec = _f(SimulationSpec(), "time stepping")
            output: OutputSpec = _f(OutputSpec(), "what is written")
            _check_name = field_validator("name")(check_name)
            _source: Optional[str] = SOURCE

        _Settings = RunSettings
    return _Settings


_Settings = None


def settings(**kw):
    """The validated settings of a run (keyword arguments of :func:`run_scene`, None: defaults).
    Raises ConfigError naming the argument."""
    from pydantic import ValidationError

    from ..config.errors import _allowed
    from ..config.problems import ConfigError, _short

    data: dict = {}
    for arg, value in kw.items():
        if value is None:
            continue
        node = data
        parts = ARGUMENTS[arg].split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    try:
        return _settings_model().model_validate(data)
    except ValidationError as exc:
        e = exc.errors(include_url=False)[0]
        loc = tuple(e.get("loc", ()))
        key = ".".join(str(p) for p in loc if isinstance(p, str))
        arg = next((a for a, k in ARGUMENTS.items() if key == k or key.startswith(k + ".")), key)
        msg = e.get("msg", "invalid").removeprefix("Value error, ")
        allowed = _allowed(loc, e)
        raise ConfigError(f"{SOURCE}: {arg}={_short(kw.get(arg))}: {msg}" + (f"; {allowed}" if allowed else ""),
                          path=SOURCE, key=arg) from None


def scene_info(builder, sim):
    """The :class:`tcement.scenes.SceneInfo` of a scene built in Python: the pendulum (pivot, bob,
    the bob's release point: the builder's before the first step, else where it is now; its contact
    radius), the foundations (the masses
    and atoms ``builder.fasten`` fastened), the hidden supports (a ceiling), the ground height,
    the contact radius, the atom mesh (median atom link length), the release time (now)."""
    from .. import links as L
    from ..render.ceiling import hidden_support_atoms
    from ..scenes import SceneInfo

    n = int(sim.mass_count)
    atom = np.asarray(sim.model.np["atom"], dtype=np.int64)
    x = sim.positions()
    info = SceneInfo()
    support = set(int(a) for a in sim.support_atoms())
    info.groups = {"all": [int(a) for a in np.unique(atom) if int(a) not in support]}
    info.ceiling_atoms = sorted(hidden_support_atoms(builder, n))
    c = getattr(builder, "collisions", None)
    info.contact_radius = float(c.radius) if c is not None else 0.0
    g = getattr(builder, "ground", None)
    info.ground_height = float(g.height) if g is not None else None
    if getattr(builder, "pendulum", None) is not None:
        pivot, bob = (int(i) for i in builder.pendulum)
        info.pivot, info.bob = pivot, bob
        # where the bob starts: the builder's position (float64, as a config's scene records it)
        # before any step, else where it is now
        info.bob_release = (np.asarray(builder.positions(), dtype=np.float64)[bob] if sim.steps == 0 else x[bob]).copy()
        info.bob_radius = float(builder.radii(info.contact_radius)[bob]) if c is not None else 0.0
    fastened = [np.asarray(ids, dtype=np.int64).reshape(-1) for ids, *_ in getattr(builder, "fastened", [])]
    if fastened:
        ids = np.unique(np.concatenate(fastened))
        info.foundation_masses = ids
        info.foundation_atoms = sorted(int(a) for a in np.unique(atom[ids]))
    table = sim.model.links
    rest = table.rest[table.type != L.CEMENT] if table.count else np.zeros(0)
    info.mesh = float(np.median(rest)) if len(rest) else 0.01
    info.cement_links = int(np.count_nonzero(sim.cement_mask()))
    info.stability_dt = float(sim.max_stable_dt())
    info.release_time = float(sim.time)
    return info


def run_scene(scene, out=None, duration: float = 1.0, fps: float = 25, dt: float | None = None, video: bool = True,
              frames: bool = True, trajectory: bool = False, camera=None, force: bool = False, *,
              name: str = "scene", description: str = "", playback_fps: float | None = None,
              resolution=(1280, 720), style: str = "lines", color_by: str | None = None, plots: bool = True,
              precision: str = "f32", arch: str = "cpu", threads: int | None = None,
              steps_per_launch: int | None = None, execution: str = "auto", check_stability: bool = True,
              render: bool = True, progress: bool | None = None, log=None, substeps: int | None = None) -> dict:
    """Run ``scene`` for ``duration`` s and write every output of ``tcement run`` into ``out``
    (default ``renders/<name>/``); returns the summary dict (also in summary.json).

    scene: a :class:`tcement.SceneBuilder`, finalized here with ``dt`` (default half its
    stability bound) and ``precision``, ``arch``, ``threads``, ``steps_per_launch`` (``substeps``,
    its old name, still works and warns), ``execution`` (the
    defaults of a config's ``simulation`` section, so a config that builds the same scene gives
    the same run bit for bit), or a finalized :class:`tcement.Simulation` (run from where it is;
    its time step, which ``dt`` may repeat, and its backend; it is left open). fps: frames per
    second of simulated time (metrics, frames, trajectory); playback_fps: of the video (default
    fps; lower is slow motion). video, frames, trajectory, plots: which outputs. camera: None
    (every visible mass of every frame kept in view), a dict as ``output.camera`` (position,
    lookat, direction, up, fov) or a :class:`tcement.render.Camera` (fixed). resolution, style,
    color_by: as in the ``output`` section. render: False draws nothing. force: replace the
    outputs of an earlier run in ``out``. progress, log: as :func:`tcement.run.run`.

    Raises ConfigError (a bad argument, named), OutputExists, ValueError (engine), and
    SimulationBlowUp after writing what was measured. There is no checkpoint (``tcement run
    --resume`` rebuilds a scene from its config, which a Python scene does not have)."""
    from .. import __version__
    from ..builder import SceneBuilder
    from ..config import dump_config
    from ..render.camera import Camera
    from ..simulation import Simulation
    from .loop import _execute
    from ..launch import steps_per_launch as _spl
    from .outputs import _atomic_write, prepare_output

    steps_per_launch = _spl(steps_per_launch, substeps, "run_scene")
    if isinstance(scene, SceneBuilder):
        builder, given = scene, None
        if dt is None:
            bound = builder.max_stable_dt()
            if not np.isfinite(bound):
                raise ValueError("run_scene: dt is needed: the scene has no link, so no stability bound to take "
                                 "half of")
            dt = 0.5 * bound
    elif isinstance(scene, Simulation):
        given, builder = scene, scene.builder
        if dt is not None and float(dt) != given.dt:
            raise ValueError(f"run_scene: dt={dt!r} differs from the time step {given.dt!r} s the Simulation was "
                             "finalized with (leave dt out)")
        dt = given.dt
        precision, arch, threads = given.model.precision, given.arch, given.threads
        steps_per_launch, execution = int(given.solver.fused), given.solver.execution
    else:
        raise TypeError(f"run_scene takes a tcement.SceneBuilder or a finalized tcement.Simulation, got "
                        f"{type(scene).__name__}")
    if isinstance(camera, Camera):  # a fixed camera, recorded as the config's camera keys
        camera = {"position": camera.position.tolist(), "lookat": camera.lookat.tolist(), "up": camera.up.tolist(),
                  "fov": camera.fov}
    cfg = settings(duration=duration, fps=fps, dt=dt, video=video, frames=frames, trajectory=trajectory,
                   camera=camera, name=name, description=description, playback_fps=playback_fps,
                   resolution=resolution, style=style,
                   color_by=color_by, plots=plots, precision=precision, arch=arch, threads=threads,
                   steps_per_launch=steps_per_launch, execution=execution, check_stability=check_stability)
    s = cfg.simulation

    def make_sim():
        sim = given
        if sim is None:
            sim = builder.finalize(dt=s.dt, precision=s.precision, arch=s.arch, threads=s.threads,
                                   steps_per_launch=s.steps_per_launch, check_stability=s.check_stability,
                                   execution=s.execution)
        if getattr(sim, "scene", None) is None:
            sim.scene = scene_info(builder, sim)
        return sim

    out_dir = prepare_output(Path(out) if out is not None else Path("renders") / cfg.name, force)
    _atomic_write(out_dir / "config.resolved.yaml",
                  dump_config(cfg, {"tcement_version": __version__, "seed": s.seed, "source": SOURCE,
                                    "scene": "built in Python (the builder holds it; this file holds the run's "
                                             "settings)"}))
    plan = {"render": bool(render), "frames": cfg.output.frames, "video": cfg.output.video, "still_at": None,
            "arch": s.arch, "checkpoint_every": 0, "trajectory": cfg.output.trajectory}
    return _execute(cfg, out_dir, plan, progress, log, make_sim=make_sim, keep_sim=given is not None)
