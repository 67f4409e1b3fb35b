"""The run loop: :func:`run`, :func:`resume` and the frame loop they share."""

from __future__ import annotations

import json
import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from .outcome import METRIC_COLUMNS, Tracker
from .outputs import (CHECKPOINT_DIR, CHECKPOINT_VERSION, NoCheckpoint, _atomic_write, _csv_text, _json_safe,
                      _save_npz, load_checkpoint, prepare_output, save_checkpoint_files)
from .rendering import _Render, color_by, playback_fps, run_framing
from .schedule import frame_schedule
from .trajectory import TRAJECTORY_FILE, TrajectoryWriter
from ..timings import Timings, startup_seconds


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a run; the message says where to resume from."""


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
        return _execute_with(cfg, out, plan, progress, log, checkpoint, startup, plotter, make_sim, keep_sim)
    finally:
        if plotter is not None:
            plotter.cancel()


def _execute_with(cfg, out: Path, plan: dict, progress, log, checkpoint, startup, plotter, make_sim=None,
                  keep_sim: bool = False) -> dict:
    from .. import __version__
    from ..config import dump_config
    from ..render.framing import camera_record
    from ..scenes import build_scene

    if log is None:
        def log(msg):
            print(msg, file=sys.stderr, flush=True)
    o = cfg.output
    s = cfg.simulation
    render, frames, video = plan["render"], plan["frames"], plan["video"]
    still_at, arch, every = plan["still_at"], plan["arch"], plan["checkpoint_every"]
    T = Timings()
    if startup is not None:
        T.add("startup", startup)
    t_start = time.perf_counter()
    if make_sim is None:
        sim = build_scene(cfg, arch=arch, timings=T)
    else:
        with T.phase("compile"):  # a scene built in Python: its finalize (fields, kernels)
            sim = make_sim()
    build_s = time.perf_counter() - t_start
    info = sim.scene
    steps_per_frame, _, nframes = frame_schedule(cfg, still_at)
    frame_dir = None
    if every and video and not frames:  # the video is encoded again from these after a resume
        frame_dir = out / CHECKPOINT_DIR / "frames"
    first = 1
    if checkpoint is not None:
        meta, snap, trk = checkpoint
        first = int(meta["frame"]) + 1
        if int(meta["steps_per_frame"]) != steps_per_frame:
            raise NoCheckpoint(f"{out}: the checkpoint has {meta['steps_per_frame']} steps per frame, the "
                               f"config gives {steps_per_frame}")
    with T.phase("measures"):
        tracker = Tracker(sim)
        framing = run_framing(sim, cfg)  # the camera of every frame (recorded also when nothing is drawn)
    cameras: list = []
    want_images = render and (frames or video or still_at is not None)
    renderer = None
    if want_images:
        with T.phase("render"):
            renderer = _Render(sim, cfg, out, frames or frame_dir is not None, video, log, frame_dir=frame_dir,
                               start=first if checkpoint is not None else 0)

    def draw(cam) -> None:  # one frame: its rendering is timed by _Render, the rest is PNG/MP4 encoding
        r0, t0 = renderer.frame_s, time.perf_counter()
        renderer.add(sim, cam)
        drawn = renderer.frame_s - r0
        T.add("render", drawn)
        T.add("encode", time.perf_counter() - t0 - drawn)

    def measure(frame: int):
        """Measure the frame; returns its camera."""
        with T.phase("measures"):
            rows.append(tracker.measure(frame))
            cam = framing.update(tracker.last_x, tracker.last_v)
            cameras.append(camera_record(cam))
        if traj is not None:
            with T.phase("trajectory"):
                _traj_add(traj, tracker, rows[-1], sim)
        return cam

    if render and renderer is None and not (frames or video):
        log("rendering off (output.frames and output.video are false)")
    traj = None
    if checkpoint is not None:
        sim.set_state(snap)
        tracker.set_state(trk, meta["tracker"])
        rows = meta["rows"]
        framing.set_state(meta["camera"]["state"])
        cameras = meta["camera"]["frames"]
        if plan.get("trajectory"):
            traj = TrajectoryWriter.reopen(out / TRAJECTORY_FILE, sim, first)
        log(f"resuming {cfg.name} at frame {first} of {nframes} (t = {rows[-1]['t']:.4g} s)")
    else:
        if plan.get("trajectory"):
            with T.phase("trajectory"):
                traj = TrajectoryWriter.create(out / TRAJECTORY_FILE, sim, cfg, steps_per_frame, __version__)
        rows = []
        cam = measure(0)
        if renderer is not None:
            draw(cam)
    steps0 = int(meta["steps0"]) if checkpoint is not None else sim.steps

    def save_checkpoint(frame: int) -> None:
        if renderer is not None:
            renderer.flush()
        t_arrays, t_data = tracker.get_state()
        meta_out = {"version": CHECKPOINT_VERSION, "tcement_version": __version__, "config": dump_config(cfg),
                    "source": cfg._source, "plan": plan, "frame": frame, "nframes": nframes,
                    "steps_per_frame": steps_per_frame, "steps0": steps0, "rows": rows, "tracker": t_data,
                    "seed": s.seed, "camera": {"state": framing.get_state(), "frames": cameras}}
        save_checkpoint_files(out, meta_out, sim.get_state(), t_arrays)

    use_bar = sys.stdout.isatty() if progress is None else progress
    bar = None
    if use_bar:
        try:
            from tqdm import tqdm

            bar = tqdm(total=nframes, initial=first - 1, unit="frame", desc=cfg.name, dynamic_ncols=True,
                       leave=True)
        except ImportError:
            bar = None
    error = None
    t_sim0 = time.perf_counter()
    sess_steps0 = sim.steps
    last_ck = int(meta["frame"]) if checkpoint is not None else None
    f = first - 1
    try:
        for f in range(first, nframes + 1):
            with T.phase("stepping"):
                tracker.advance(steps_per_frame)
            cam = measure(f)
            if renderer is not None:
                draw(cam)
            if every and f % every == 0 and f < nframes:
                with T.phase("outputs"):
                    save_checkpoint(f)
                last_ck = f
            if bar is not None:
                el = time.perf_counter() - t_sim0
                bar.set_postfix_str(f"t={rows[-1]['t']:.3f}s {(sim.steps - sess_steps0) / max(el, 1e-9):.0f} "
                                    f"steps/s frag={rows[-1]['fragments']}", refresh=False)
                bar.update(1)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        if renderer is not None:
            renderer.close(discard=True)
        if traj is not None:
            traj.close()
        if not keep_sim:
            sim.close()
        where = (f"the last checkpoint is frame {last_ck}: continue with `tcement run --resume {out}`"
                 if last_ck is not None else "no checkpoint was written yet")
        raise RunInterrupted(f"run interrupted at frame {f} of {nframes}; {where}") from None
    except Exception as e:  # SimulationBlowUp and friends: keep what was measured
        error = e
    finally:
        if bar is not None:
            bar.close()
    sim_s = time.perf_counter() - t_sim0
    still_path = None
    if still_at is not None and renderer is not None and renderer.active and error is None:
        r0 = renderer.frame_s
        img = renderer.image(sim)
        T.add("render", renderer.frame_s - r0)
        if img is not None:
            from ..video import write_png

            still_path = out / f"still_{rows[-1]['t']:.3f}.png"
            with T.phase("encode"):
                write_png(still_path, img)
    if renderer is not None:
        with T.phase("encode"):  # the video's last frames and its file
            renderer.close(discard=error is not None)
    if traj is not None:
        with T.phase("trajectory"):
            traj.close(complete=error is None)
    t_out = time.perf_counter()
    want_plots = o.plots and len(rows) > 1
    if want_plots and plotter is not None and not plotter.send(rows, out, cfg.name):
        plotter = None
    steps = sim.steps - steps0
    sess_steps = sim.steps - sess_steps0
    stats = sim.stats()
    breaks = sim.break_log()
    atom = sim.model.np["atom"]
    t_rel = info.release_time
    for b in breaks:
        b["t"] = b["t"] - t_rel
        b["atom_i"] = int(atom[b["mass_i"]])
        b["atom_j"] = int(atom[b["mass_j"]])
    _atomic_write(out / "breaks.csv", _csv_text(breaks, ["step", "t", "link", "mass_i", "mass_j", "atom_i",
                                                         "atom_j", "level", "x", "y", "z", "cause"]))
    _atomic_write(out / "metrics.csv", _csv_text(rows, METRIC_COLUMNS))
    final = sim.get_state()
    final["positions"] = sim.positions()
    final["previous_positions"] = sim.previous_positions()
    final["time"] = np.array(sim.time)
    final["damage"] = sim.damages()
    _save_npz(out / "state_final.npz", final)
    T.add("outputs", time.perf_counter() - t_out)
    if want_plots:
        with T.phase("plots"):
            why = plotter.wait() if plotter is not None else "no helper"
            if why is not None:  # drawn here after all
                try:
                    from ..plots import plot_metrics

                    plot_metrics(rows, out, title=cfg.name)
                except ImportError:
                    pass
                except Exception as e:
                    log(f"plots skipped: {type(e).__name__}: {e}")
    wall = time.perf_counter() - t_start
    summary = {
        "name": cfg.name,
        "description": cfg.description,
        "config": cfg._source,
        "tcement_version": __version__,
        "seed": s.seed,
        "masses": int(sim.mass_count),
        "links": int(sim.link_count),
        "cement_links": int(np.count_nonzero(sim.cement_mask())),
        "atoms": int(len(tracker.atoms)),
        "dt": s.dt,
        "stability_dt": info.stability_dt,
        "precision": s.precision,
        "arch": arch,
        "execution": dict(sim.execution),
        "fps": o.fps,
        "playback_fps": playback_fps(o),
        "slow_motion": o.fps / playback_fps(o),
        "resolution": [int(v) for v in o.resolution],
        "style": o.style,
        "color_by": color_by(o),
        "frames": len(rows),
        "steps_per_frame": steps_per_frame,
        "t_release": t_rel,
        "duration": rows[-1]["t"],
        "steps": int(sim.steps),
        "steps_after_release": int(steps),
        "resumed_from_frame": first - 1 if checkpoint is not None else None,
        "build_time_s": build_s,
        "sim_wall_s": sim_s,
        "wall_time_s": wall,
        "steps_per_s": sess_steps / sim_s if sim_s > 0 and sess_steps else None,
        "stepping": {"steps": int(sess_steps), "time_s": T.get("stepping"),
                     "steps_per_s": sess_steps / T.get("stepping") if T.get("stepping") > 0 and sess_steps else None},
        "broken_links": int(sim.broken_links()),
        "fragments_final": rows[-1]["fragments"],
        "fragment_sizes_final": sorted((len(g) for g in tracker.last.get("frags", [])), reverse=True),
        "attached_atoms_final": rows[-1]["attached_atoms"],
        "t_first_break": (breaks[0]["t"] if breaks else None),
        "energy_final": {k: float(v) for k, v in sim.energy().items()},
        "grid": stats,
        "rendered_frames": (renderer.count + renderer.replayed) if renderer is not None else 0,
        "render_time_s": renderer.frame_s if renderer is not None else 0.0,
        "trajectory": TRAJECTORY_FILE if traj is not None else None,
        "trajectory_time_s": traj.write_s if traj is not None else 0.0,
        "still": str(still_path) if still_path else None,
        "camera": cameras,
        "error": None if error is None else f"{type(error).__name__}: {error}",
    }
    summary.update(tracker.outcomes(rows))
    summary["timings"] = T.report(wall)
    _atomic_write(out / "summary.json", json.dumps(_json_safe(summary), indent=2) + "\n")
    if not keep_sim:
        sim.close()
    if error is not None:
        log(f"the run stopped at frame {len(rows) - 1} of {nframes}; what was measured until then is in {out}")
        raise error
    if (out / CHECKPOINT_DIR).exists():
        shutil.rmtree(out / CHECKPOINT_DIR)
    summary["out_dir"] = str(out)
    return summary


def _traj_add(traj, tracker, row, sim) -> None:
    """One frame of trajectory.h5 from what the tracker has just measured."""
    traj.add(row["t"], sim.steps, tracker.last_x, tracker.last_v, tracker.last.get("frags", []), row["broken_links"])
