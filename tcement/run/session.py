"""One run from its built scene to its files: :class:`RunSession`, the stages that
:func:`tcement.run.run`, :func:`tcement.run.resume` and :func:`tcement.run_scene` share.

The stages, in order (:meth:`RunSession.execute`):

1. ``build``: the simulation (from the config, or the caller's ``make_sim``), the frame
   schedule, the tracker of per-frame measures, the camera framing and the renderer;
2. ``begin``: a fresh start (frame 0 measured and drawn, the trajectory file created) or the
   state of a checkpoint put back;
3. ``step_frames``: step, measure, draw and checkpoint frame after frame, with the progress bar;
   Ctrl-C leaves the last checkpoint and raises RunInterrupted; an error (a blow-up) stops the
   loop and is raised after the outputs of what was measured are written;
4. ``close_media``: the still, the video's last frames and the trajectory file;
5. ``write_outputs``: breaks.csv, metrics.csv, state_final.npz and the plots;
6. ``summary``: summary.json.

Every stage adds its wall time to the run's :class:`tcement.timings.Timings` (summary.json's
``timings``).
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from .outcome import METRIC_COLUMNS, Tracker
from .outputs import (CHECKPOINT_DIR, CHECKPOINT_VERSION, NoCheckpoint, _atomic_write, _csv_text, _json_safe,
                      _save_npz, save_checkpoint_files)
from .rendering import _Render, color_by, playback_fps, run_framing
from .schedule import frame_schedule
from .trajectory import TRAJECTORY_FILE, TrajectoryWriter
from ..timings import Timings

#: The columns of breaks.csv, in order.
BREAK_COLUMNS = ["step", "t", "link", "mass_i", "mass_j", "atom_i", "atom_j", "level", "x", "y", "z", "cause"]


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a run; the message says where to resume from."""


class RunSession:
    """The state of one run while it goes through its stages (see the module doc).

    cfg: a Config, or the settings of :func:`tcement.run.scene.run_scene`; out: the output
    folder; plan: what to produce (render, frames, video, still_at, arch, checkpoint_every,
    trajectory); checkpoint: ``(meta, snapshot, tracker arrays)`` to resume from; startup: the
    process's start-up seconds; plotter: a background plot helper or None; make_sim: a function
    returning the finalized Simulation (default: ``build_scene(cfg)``); keep_sim: leave it open
    at the end (the caller's)."""

    def __init__(self, cfg, out: Path, plan: dict, progress, log, checkpoint=None, startup=None, plotter=None,
                 make_sim=None, keep_sim: bool = False):
        self.cfg, self.out, self.plan = cfg, out, plan
        self.progress = progress
        self.log = log if log is not None else (lambda msg: print(msg, file=sys.stderr, flush=True))
        self.checkpoint = checkpoint
        self.plotter = plotter
        self.make_sim = make_sim
        self.keep_sim = keep_sim
        self.T = Timings()
        if startup is not None:
            self.T.add("startup", startup)
        self.rows: list = []
        self.cameras: list = []
        self.renderer = None
        self.traj = None
        self.error = None
        self.still_path = None

    # ------------------------------------------------------------------ 1. build
    def build(self) -> None:
        from ..scenes import build_scene

        cfg, plan, T = self.cfg, self.plan, self.T
        render, frames, video = plan["render"], plan["frames"], plan["video"]
        self.t_start = time.perf_counter()
        if self.make_sim is None:
            self.sim = build_scene(cfg, arch=plan["arch"], timings=T)
        else:
            with T.phase("compile"):  # a scene built in Python: its finalize (fields, kernels)
                self.sim = self.make_sim()
        self.build_s = time.perf_counter() - self.t_start
        self.info = self.sim.scene
        self.steps_per_frame, _, self.nframes = frame_schedule(cfg, plan["still_at"])
        frame_dir = None
        if plan["checkpoint_every"] and video and not frames:  # the video is encoded again from these
            frame_dir = self.out / CHECKPOINT_DIR / "frames"
        self.first = 1
        if self.checkpoint is not None:
            meta = self.checkpoint[0]
            self.first = int(meta["frame"]) + 1
            if int(meta["steps_per_frame"]) != self.steps_per_frame:
                raise NoCheckpoint(f"{self.out}: the checkpoint has {meta['steps_per_frame']} steps per frame, the "
                                   f"config gives {self.steps_per_frame}")
        with T.phase("measures"):
            self.tracker = Tracker(self.sim)
            self.framing = run_framing(self.sim, cfg)  # every frame's camera (recorded also when nothing is drawn)
        if render and (frames or video or plan["still_at"] is not None):
            with T.phase("render"):
                self.renderer = _Render(self.sim, cfg, self.out, frames or frame_dir is not None, video, self.log,
                                        frame_dir=frame_dir, start=self.first if self.checkpoint is not None else 0)
        elif render and not (frames or video):
            self.log("rendering off (output.frames and output.video are false)")

    # ------------------------------------------------------------------ per frame
    def draw(self, cam) -> None:
        """One frame's picture: its rendering is timed by _Render, the rest is PNG/MP4 encoding."""
        if self.renderer is None:
            return
        r = self.renderer
        r0, t0 = r.frame_s, time.perf_counter()
        r.add(self.sim, cam)
        drawn = r.frame_s - r0
        self.T.add("render", drawn)
        self.T.add("encode", time.perf_counter() - t0 - drawn)

    def measure(self, frame: int):
        """Measure the frame (metrics row, camera, trajectory); returns its camera."""
        from ..render.framing import camera_record

        with self.T.phase("measures"):
            self.rows.append(self.tracker.measure(frame))
            cam = self.framing.update(self.tracker.last_x, self.tracker.last_v)
            self.cameras.append(camera_record(cam))
        if self.traj is not None:
            with self.T.phase("trajectory"):
                row, tr = self.rows[-1], self.tracker
                label = self.traj.labels_of(tr.atoms, tr.labels[-1])  # the tracker's, not found again
                self.traj.add(row["t"], self.sim.steps, tr.last_x, tr.last_v, label, row["broken_links"])
        return cam

    # ------------------------------------------------------------------ 2. begin
    def begin(self) -> None:
        from .. import __version__

        sim, plan = self.sim, self.plan
        if self.checkpoint is not None:
            meta, snap, trk = self.checkpoint
            sim.set_state(snap)
            self.tracker.set_state(trk, meta["tracker"])
            self.rows = meta["rows"]
            self.framing.set_state(meta["camera"]["state"])
            self.cameras = meta["camera"]["frames"]
            if plan.get("trajectory"):
                self.traj = TrajectoryWriter.reopen(self.out / TRAJECTORY_FILE, sim, self.first)
            self.log(f"resuming {self.cfg.name} at frame {self.first} of {self.nframes} "
                     f"(t = {self.rows[-1]['t']:.4g} s)")
            self.steps0 = int(meta["steps0"])
        else:
            if plan.get("trajectory"):
                with self.T.phase("trajectory"):
                    self.traj = TrajectoryWriter.create(self.out / TRAJECTORY_FILE, sim, self.cfg,
                                                        self.steps_per_frame, __version__)
            self.draw(self.measure(0))
            self.steps0 = sim.steps

    def save_checkpoint(self, frame: int) -> None:
        from .. import __version__
        from ..config import dump_config

        if self.renderer is not None:
            self.renderer.flush()
        t_arrays, t_data = self.tracker.get_state()
        cfg = self.cfg
        meta_out = {"version": CHECKPOINT_VERSION, "tcement_version": __version__, "config": dump_config(cfg),
                    "source": cfg._source, "plan": self.plan, "frame": frame, "nframes": self.nframes,
                    "steps_per_frame": self.steps_per_frame, "steps0": self.steps0, "rows": self.rows,
                    "tracker": t_data, "seed": cfg.simulation.seed,
                    "camera": {"state": self.framing.get_state(), "frames": self.cameras}}
        save_checkpoint_files(self.out, meta_out, self.sim.get_state(), t_arrays)

    # ------------------------------------------------------------------ 3. the frames
    def _progress_bar(self):
        use_bar = sys.stdout.isatty() if self.progress is None else self.progress
        if not use_bar:
            return None
        try:
            from tqdm import tqdm
        except ImportError:
            return None
        return tqdm(total=self.nframes, initial=self.first - 1, unit="frame", desc=self.cfg.name,
                    dynamic_ncols=True, leave=True)

    def step_frames(self) -> None:
        sim, T, every = self.sim, self.T, self.plan["checkpoint_every"]
        bar = self._progress_bar()
        t_sim0 = time.perf_counter()
        self.sess_steps0 = sim.steps
        last_ck = int(self.checkpoint[0]["frame"]) if self.checkpoint is not None else None
        f = self.first - 1
        try:
            for f in range(self.first, self.nframes + 1):
                with T.phase("stepping"):
                    self.tracker.advance(self.steps_per_frame)
                self.draw(self.measure(f))
                if every and f % every == 0 and f < self.nframes:
                    with T.phase("outputs"):
                        self.save_checkpoint(f)
                    last_ck = f
                if bar is not None:
                    el = time.perf_counter() - t_sim0
                    rate = (sim.steps - self.sess_steps0) / max(el, 1e-9)
                    bar.set_postfix_str(f"t={self.rows[-1]['t']:.3f}s {rate:.0f} steps/s "
                                        f"frag={self.rows[-1]['fragments']}", refresh=False)
                    bar.update(1)
        except KeyboardInterrupt:
            if bar is not None:
                bar.close()
            if self.renderer is not None:
                self.renderer.close(discard=True)
            if self.traj is not None:
                self.traj.close()
            if not self.keep_sim:
                sim.close()
            where = (f"the last checkpoint is frame {last_ck}: continue with `tcement run --resume {self.out}`"
                     if last_ck is not None else "no checkpoint was written yet")
            raise RunInterrupted(f"run interrupted at frame {f} of {self.nframes}; {where}") from None
        except Exception as e:  # SimulationBlowUp and friends: keep what was measured
            self.error = e
        finally:
            if bar is not None:
                bar.close()
        self.sim_s = time.perf_counter() - t_sim0

    # ------------------------------------------------------------------ 4. still, video, trajectory
    def close_media(self) -> None:
        r, T = self.renderer, self.T
        if self.plan["still_at"] is not None and r is not None and r.active and self.error is None:
            r0 = r.frame_s
            img = r.image(self.sim)
            T.add("render", r.frame_s - r0)
            if img is not None:
                from ..video import write_png

                self.still_path = self.out / f"still_{self.rows[-1]['t']:.3f}.png"
                with T.phase("encode"):
                    write_png(self.still_path, img)
        if r is not None:
            with T.phase("encode"):  # the video's last frames and its file
                r.close(discard=self.error is not None)
        if self.traj is not None:
            with T.phase("trajectory"):
                self.traj.close(complete=self.error is None)

    # ------------------------------------------------------------------ 5. files
    def write_outputs(self) -> None:
        sim, out, rows = self.sim, self.out, self.rows
        t_out = time.perf_counter()
        want_plots = self.cfg.output.plots and len(rows) > 1
        if want_plots and self.plotter is not None and not self.plotter.send(rows, out, self.cfg.name):
            self.plotter = None
        self.stats = sim.stats()
        breaks = sim.break_log()
        atom = sim.model.np["atom"]
        for b in breaks:
            b["t"] = b["t"] - self.info.release_time
            b["atom_i"] = int(atom[b["mass_i"]])
            b["atom_j"] = int(atom[b["mass_j"]])
        self.breaks = breaks
        _atomic_write(out / "breaks.csv", _csv_text(breaks, BREAK_COLUMNS))
        _atomic_write(out / "metrics.csv", _csv_text(rows, METRIC_COLUMNS))
        final = sim.get_state()
        final["positions"] = sim.positions()
        final["previous_positions"] = sim.previous_positions()
        final["time"] = np.array(sim.time)
        final["damage"] = sim.damages()
        _save_npz(out / "state_final.npz", final)
        self.T.add("outputs", time.perf_counter() - t_out)
        if want_plots:
            with self.T.phase("plots"):
                why = self.plotter.wait() if self.plotter is not None else "no helper"
                if why is not None:  # drawn here after all
                    try:
                        from ..plots import plot_metrics

                        plot_metrics(rows, out, title=self.cfg.name)
                    except ImportError:
                        pass
                    except Exception as e:
                        self.log(f"plots skipped: {type(e).__name__}: {e}")

    # ------------------------------------------------------------------ 6. summary.json
    def summary(self) -> dict:
        from .. import __version__

        cfg, sim, rows, T, r, traj = self.cfg, self.sim, self.rows, self.T, self.renderer, self.traj
        o, s = cfg.output, cfg.simulation
        wall = time.perf_counter() - self.t_start
        sess_steps = sim.steps - self.sess_steps0
        sim_s, breaks, error = self.sim_s, self.breaks, self.error
        summary = {
            "name": cfg.name,
            "description": cfg.description,
            "config": cfg._source,
            "tcement_version": __version__,
            "seed": s.seed,
            "masses": int(sim.mass_count),
            "links": int(sim.link_count),
            "cement_links": int(np.count_nonzero(sim.cement_mask())),
            "atoms": int(len(self.tracker.atoms)),
            "dt": s.dt,
            "stability_dt": self.info.stability_dt,
            "precision": s.precision,
            "arch": self.plan["arch"],
            "execution": dict(sim.execution),
            "fps": o.fps,
            "playback_fps": playback_fps(o),
            "slow_motion": o.fps / playback_fps(o),
            "resolution": [int(v) for v in o.resolution],
            "style": o.style,
            "color_by": color_by(o),
            "frames": len(rows),
            "steps_per_frame": self.steps_per_frame,
            "t_release": self.info.release_time,
            "duration": rows[-1]["t"],
            "steps": int(sim.steps),
            "steps_after_release": int(sim.steps - self.steps0),
            "resumed_from_frame": self.first - 1 if self.checkpoint is not None else None,
            "build_time_s": self.build_s,
            "sim_wall_s": sim_s,
            "wall_time_s": wall,
            "steps_per_s": sess_steps / sim_s if sim_s > 0 and sess_steps else None,
            "stepping": {"steps": int(sess_steps), "time_s": T.get("stepping"),
                         "steps_per_s": (sess_steps / T.get("stepping") if T.get("stepping") > 0 and sess_steps
                                         else None)},
            "broken_links": int(sim.broken_links()),
            "fragments_final": rows[-1]["fragments"],
            "fragment_sizes_final": sorted((len(g) for g in self.tracker.last.get("frags", [])), reverse=True),
            "attached_atoms_final": rows[-1]["attached_atoms"],
            "t_first_break": (breaks[0]["t"] if breaks else None),
            "energy_final": {k: float(v) for k, v in sim.energy().items()},
            "grid": self.stats,
            "rendered_frames": (r.count + r.replayed) if r is not None else 0,
            "render_time_s": r.frame_s if r is not None else 0.0,
            "trajectory": TRAJECTORY_FILE if traj is not None else None,
            "trajectory_time_s": traj.write_s if traj is not None else 0.0,
            "still": str(self.still_path) if self.still_path else None,
            "camera": self.cameras,
            "error": None if error is None else f"{type(error).__name__}: {error}",
        }
        summary.update(self.tracker.outcomes(rows))
        summary["timings"] = T.report(wall)
        _atomic_write(self.out / "summary.json", json.dumps(_json_safe(summary), indent=2) + "\n")
        return summary

    # ------------------------------------------------------------------ all of it
    def execute(self) -> dict:
        """The stages in order; returns the summary (with ``out_dir``). Raises the error that
        stopped the frames (after writing what was measured) or RunInterrupted."""
        self.build()
        self.begin()
        self.step_frames()
        self.close_media()
        self.write_outputs()
        summary = self.summary()
        if not self.keep_sim:
            self.sim.close()
        if self.error is not None:
            self.log(f"the run stopped at frame {len(self.rows) - 1} of {self.nframes}; what was measured until "
                     f"then is in {self.out}")
            raise self.error
        if (self.out / CHECKPOINT_DIR).exists():
            shutil.rmtree(self.out / CHECKPOINT_DIR)
        summary["out_dir"] = str(self.out)
        return summary
