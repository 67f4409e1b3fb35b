"""Runs from a config: :func:`run` and :func:`resume`, and :func:`_execute`, which hands a run to
the stages of :class:`tcement.run.session.RunSession` (also what ``tc.run_scene`` uses)."""

from __future__ import annotations

import math
from pathlib import Path

from .outputs import NoCheckpoint, _atomic_write, load_checkpoint, prepare_output
from .session import RunInterrupted, RunSession  # noqa: F401  (RunInterrupted: re-exported)
from ..timings import startup_seconds


def run(cfg, out_dir=None, force: bool = False, render: bool = True, frames: bool | None = None,
        video: bool | None = None, still_at: float | None = None, arch: str | None = None,
        progress: bool | None = None, log=None, checkpoint_every: int | None = None,
        trajectory: bool | None = None, background_plots: bool = False) -> dict:
    """Run ``cfg`` headless and write its outputs into ``out_dir`` (default ``renders/<name>/``).

    render: False skips rendering altogether; frames / video default to the config's output
    section. still_at (s since release): stop there and write ``still_<t>.png`` (no video, no
    checkpoint). checkpoint_every (frames; default ``output.checkpoint_every``, 0 = off): save
    the run's state to ``checkpoint/`` so :func:`resume` can continue it. trajectory (default
    ``output.trajectory``): write ``trajectory.h5`` frame by frame (see
    :mod:`tcement.run.trajectory`). progress: a tqdm bar
    (default: only when stdout is a terminal). log: one-line messages (default: print to
    stderr). background_plots: draw the plots in a helper process started with the run, which
    imports matplotlib on another core meanwhile (``tcement run`` does; a warm process that has
    matplotlib loaded already draws faster itself). Returns the summary dict (also written to summary.json). Raises OutputExists,
    ConfigError, ValueError (engine), SimulationBlowUp (after writing what was measured),
    RunInterrupted (Ctrl-C / SIGTERM; the checkpoint stays)."""
    from .. import __version__
    from ..config import dump_config

    startup = startup_seconds()
    o = cfg.output
    s = cfg.simulation
    frames = o.frames if frames is None else bool(frames)
    video = o.video if video is None else bool(video)
    if still_at is not None:
        if not math.isfinite(still_at) or still_at < 0:
            raise ValueError(f"--frame must be a time >= 0 s, got {still_at!r}")
        frames = video = False
    every = o.checkpoint_every if checkpoint_every is None else int(checkpoint_every)
    if every < 0:
        raise ValueError(f"checkpoint_every must be a number of frames >= 0, got {every}")
    if still_at is not None:
        every = 0
    out = prepare_output(Path(out_dir) if out_dir is not None else Path("renders") / cfg.name, force)
    _atomic_write(out / "config.resolved.yaml",
                  dump_config(cfg, {"tcement_version": __version__, "seed": s.seed, "source": cfg._source}))
    plan = {"render": bool(render), "frames": frames, "video": video, "still_at": still_at,
            "arch": arch or s.arch, "checkpoint_every": every,
            "trajectory": bool(getattr(o, "trajectory", False) if trajectory is None else trajectory)}
    return _execute(cfg, out, plan, progress, log, startup=startup, background_plots=background_plots)


def resume(out_dir, progress: bool | None = None, log=None, cfg=None, background_plots: bool = False) -> dict:
    """Continue the run whose outputs are in ``out_dir`` from its last checkpoint, with the
    config, options and backend it was started with. The outputs are those an uninterrupted
    run writes (summary.json differs only in ``RUN_DEPENDENT_KEYS``). ``cfg``: optionally the
    config the caller expects; it must resolve to the checkpoint's. Raises NoCheckpoint."""
    import yaml

    from .. import __version__
    from ..config import ConfigError, dump_config, parse_config

    startup = startup_seconds()
    out = Path(out_dir)
    meta, snap, trk = load_checkpoint(out)
    if meta.get("tcement_version") != __version__:
        raise NoCheckpoint(f"{out}: the checkpoint was written by tcement {meta.get('tcement_version')}, this is "
                           f"{__version__}: resuming could not reproduce the run")
    saved = parse_config(yaml.safe_load(meta["config"]), source=meta.get("source") or str(out))
    if cfg is not None and dump_config(cfg) != meta["config"]:
        raise ConfigError(f"{getattr(cfg, '_source', '<config>')}: differs from the config of the run in {out} "
                          "(resume without CONFIG, or start a new run)")
    return _execute(saved, out, meta["plan"], progress, log, checkpoint=(meta, snap, trk), startup=startup,
                    background_plots=background_plots)


def _execute(cfg, out: Path, plan: dict, progress, log, checkpoint=None, startup=None,
             background_plots: bool = False, make_sim=None, keep_sim: bool = False) -> dict:
    """The run of ``cfg`` (a Config, or the settings of :func:`tcement.run.scene.run_scene`) into
    ``out``. make_sim: a function returning the finalized Simulation (default: build_scene(cfg));
    keep_sim: leave it open at the end (the caller's)."""
    plotter = None
    if background_plots and cfg.output.plots:
        from .plotter import BackgroundPlots

        plotter = BackgroundPlots.start()
    try:
        return RunSession(cfg, out, plan, progress, log, checkpoint, startup, plotter, make_sim, keep_sim).execute()
    finally:
        if plotter is not None:
            plotter.cancel()
