"""Headless run loop of ``tcement run``: build the scene (construction stage), step it frame by
frame, measure, optionally render, and write the outputs of one run into a folder::

    metrics.csv           one row per frame (t since release, energies, broken links, fragments, ...)
    breaks.csv            the break log (every cement link that reached zone 4)
    summary.json          counts, timings and the outcome measures below
    config.resolved.yaml  the validated config with every default, the tcement version and seed
    frames/, <name>.mp4   when tcement.render is available and Vulkan works (optional)
    plots/*.png           from the metrics, when matplotlib is there

    state_final.npz       the full final state (see Simulation.get_state) plus float64 positions
    checkpoint/           while running (every ``output.checkpoint_every`` frames): the state of
                          the run so far, for ``tcement run --resume DIR``; removed at a good end

All times in the outputs are seconds since the release (the end of the construction stage,
``t_release`` in the summary). Every file is written under a temporary name and renamed.

Outcome measures (summary.json):

* ``t_impact``: when the pendulum's bob first touches an atom (probed every 1 ms; null without
  pendulum or contact).
* ``fragments_after_impact``: fragments ``impact_window_s`` (0.1 s) after ``t_impact``, once the
  impact has done its work; ``t_first_landing``: when a detached part first touches the ground.
* ``landings``: for every final fragment not attached to a support (the ceiling): ``t_land`` (first
  frame after the impact where its own masses touch the ground while they did not at the frame
  before), ``t_rest`` (first frame after ``t_land`` where the fastest of its masses is slower than
  ``REST_SPEED``), ``rest_delay = t_rest - t_land``, ``on_ground_at_impact`` (a wall standing on
  the ground), ``reached_ground``, ``on_ground_end``, ``at_rest_end`` and ``speed_end``.
* ``all_detached_landed``: every final fragment not attached to a support has reached the ground;
  ``t_all_landed`` the last landing; ``max_rest_delay`` the largest ``rest_delay`` (null if one
  never came to rest).
* ``main_yaw_deg``, ``main_slide_m``, ``main_height_m``: rotation about the vertical axis (best fit,
  degrees), horizontal displacement of the centroid and vertical extent of the largest fragment
  (its masses compared with their positions at the release).
* ``foundation_max_displacement_m``: the largest displacement of a mass of a fastened atom.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["run", "resume", "OutputExists", "NoCheckpoint", "RunInterrupted", "prepare_output", "Tracker",
           "load_checkpoint", "REST_SPEED", "METRIC_COLUMNS", "RUN_DEPENDENT_KEYS"]

#: Speed (m/s) below which a fragment counts as at rest.
REST_SPEED = 0.01
#: "Right after the impact" (s): fragments are counted this long after the bob first touches.
IMPACT_WINDOW = 0.1

METRIC_COLUMNS = ["frame", "t", "kinetic", "potential", "total", "broken_links", "fragments", "attached_atoms",
                  "grounded_fragments", "airborne_fragments", "max_speed", "bob_contact", "main_fragment_atoms",
                  "main_yaw_deg", "main_slide_m", "main_height_m", "foundation_displacement_m"]

OUTPUT_NAMES = ("metrics.csv", "summary.json", "breaks.csv", "config.resolved.yaml", "state_final.npz")

#: Keys of summary.json that say how the run went on this machine (timings, resuming), not what
#: was simulated: everything else is identical between an uninterrupted and a resumed run.
RUN_DEPENDENT_KEYS = ("build_time_s", "sim_wall_s", "wall_time_s", "steps_per_s", "render_time_s",
                      "resumed_from_frame", "out_dir")

CHECKPOINT_DIR = "checkpoint"
CHECKPOINT_FILE = "state.npz"
CHECKPOINT_VERSION = 1


class OutputExists(FileExistsError):
    """The output folder exists and is not empty (use --force)."""


class NoCheckpoint(FileNotFoundError):
    """``--resume DIR``: DIR holds no checkpoint to continue from."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a run; the message says where to resume from."""


def _atomic_write(path: Path, text: str) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def prepare_output(out: Path, force: bool) -> Path:
    """Create ``out``; refuse an existing non-empty folder unless ``force`` (then only the files a
    run writes are removed: frames/, plots/, *.mp4 and the four data files)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputExists(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise OutputExists(f"{out}: the output folder exists and is not empty; use --force to overwrite "
                               "it or --out DIR for another one")
        for name in OUTPUT_NAMES:
            (out / name).unlink(missing_ok=True)
        for sub in ("frames", "plots", CHECKPOINT_DIR):
            p = out / sub
            if p.is_symlink():  # never follow a link out of the folder the user named
                p.unlink()
            elif p.is_dir():
                shutil.rmtree(p)
        for p in out.glob("*.mp4"):
            p.unlink()
        for p in out.glob("still_*.png"):
            p.unlink()
    out.mkdir(parents=True, exist_ok=True)
    return out


def _yaw_deg(ref: np.ndarray, cur: np.ndarray) -> float:
    """Best-fit rotation about z (degrees) taking the xy points ``ref`` to ``cur``."""
    p = ref[:, :2] - ref[:, :2].mean(0)
    q = cur[:, :2] - cur[:, :2].mean(0)
    s = float(np.sum(p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]))
    c = float(np.sum(p[:, 0] * q[:, 0] + p[:, 1] * q[:, 1]))
    return math.degrees(math.atan2(s, c))


class Tracker:
    """Per-frame measures of a running simulation (numpy only; nothing here steps physics)."""

    def __init__(self, sim, rest_speed: float = REST_SPEED, impact_window: float = IMPACT_WINDOW):
        self.sim = sim
        self.impact_window = float(impact_window)
        info = getattr(sim, "scene", None)
        self.info = info
        m = sim.model.np
        self.atom = np.asarray(m["atom"], dtype=np.int64)
        self.fixed = np.asarray(m["fixed"], dtype=bool)
        sup = sim.support_atoms()
        self.atoms = np.array(sorted(set(np.unique(self.atom).tolist()) - set(sup)), dtype=np.int64)
        self.atom_index = {int(a): k for k, a in enumerate(self.atoms)}
        self.mobile_mask = np.isin(self.atom, self.atoms)
        self.masses_of = [np.nonzero(self.atom == a)[0] for a in self.atoms]
        self.rest_speed = float(rest_speed)
        self.t0 = sim.time
        self.x0 = sim.positions()
        g = sim.builder.ground
        self.ground_h = None if g is None else g.height
        r = info.contact_radius if info is not None else 0.0
        if g is not None:
            self.ground_r = (g.radius if g.radius is not None else r)
        else:
            self.ground_r = 0.0
        self.ground_tol = max(0.25 * r, 1e-4)
        self.bob = info.bob if info is not None else None
        self.bob_reach = (info.bob_radius + r) if info is not None else 0.0
        self.found = np.asarray(info.foundation_atoms if info is not None else [], dtype=np.int64)
        self.found_masses = np.nonzero(np.isin(self.atom, self.found))[0]
        self.t_impact = None
        # per frame, per atom: fragment label, grounded (fragment touches ground), max speed
        self.times: list[float] = []
        self.labels: list[np.ndarray] = []
        self.grounded: list[np.ndarray] = []
        self.own_grounded: list[np.ndarray] = []
        self.speed: list[np.ndarray] = []
        self.attached: list[np.ndarray] = []
        self.last = {}

    # per-frame series kept for the outcomes, and how a checkpoint stores them
    _SERIES = (("labels", np.int64), ("grounded", bool), ("own_grounded", bool), ("speed", np.float64),
               ("attached", bool))

    def get_state(self) -> tuple[dict, dict]:
        """(arrays, plain data) holding everything measured so far, for a checkpoint."""
        na = len(self.atoms)
        arrays = {"times": np.asarray(self.times, np.float64)}
        for name, dt in self._SERIES:
            seq = getattr(self, name)
            arrays[name] = np.asarray(seq, dtype=dt).reshape(len(seq), na)
        last = self.last
        data = {"t_impact": self.t_impact,
                "last": {"frags": [[int(a) for a in g] for g in last.get("frags", [])],
                         "att": sorted(int(a) for a in last.get("att", ())),
                         "main": [int(a) for a in last.get("main", [])]}}
        return arrays, data

    def set_state(self, arrays: dict, data: dict) -> None:
        self.times = [float(t) for t in arrays["times"]]
        for name, dt in self._SERIES:
            setattr(self, name, [np.asarray(r, dtype=dt) for r in arrays[name]])
        self.t_impact = data["t_impact"]
        last = data["last"]
        self.last = {"frags": [list(g) for g in last["frags"]], "att": set(last["att"]), "main": list(last["main"])}

    def bob_touches(self, x) -> bool:
        if self.bob is None or not self.mobile_mask.any():
            return False
        return bool(np.linalg.norm(x[self.mobile_mask] - x[self.bob], axis=1).min() < self.bob_reach)

    def advance(self, nsteps: int, probe_every: float = 1e-3) -> None:
        """Step ``nsteps``; until the bob first touches an atom, look for that every ``probe_every``
        seconds of simulated time so ``t_impact`` is known finer than a frame."""
        sim = self.sim
        if self.bob is None or self.t_impact is not None:
            sim.step(nsteps)
            return
        chunk = max(1, int(round(probe_every / sim.dt)))
        fused = int(getattr(getattr(sim, "solver", None), "fused", 1) or 1)
        chunk = max(fused, fused * int(round(chunk / fused)))  # whole fused launches
        done = 0
        while done < nsteps:
            k = min(chunk, nsteps - done)
            sim.step(k)
            done += k
            if self.t_impact is None and self.bob_touches(sim.positions()):
                self.t_impact = sim.time - self.t0
                sim.step(nsteps - done)
                return

    def measure(self, frame: int) -> dict:
        sim = self.sim
        x = sim.positions()
        v = sim.velocities()
        t = sim.time - self.t0
        frags = sim.fragments()
        att = set(sim.attached_to_supports())
        na = len(self.atoms)
        label = np.full(na, -1, np.int64)
        for k, g in enumerate(frags):
            for a in g:
                if int(a) in self.atom_index:
                    label[self.atom_index[int(a)]] = k
        sp = np.linalg.norm(v, axis=1)
        aspeed = np.array([float(sp[ms].max()) if len(ms) else 0.0 for ms in self.masses_of])
        if self.ground_h is not None:
            on = x[:, 2] - self.ground_h < self.ground_r + self.ground_tol
            aon = np.array([bool(on[ms].any()) for ms in self.masses_of])
        else:
            aon = np.zeros(na, bool)
        fgr = np.zeros(len(frags), bool)
        for k in range(len(frags)):
            fgr[k] = bool(aon[label == k].any())
        grounded = fgr[label] if na else np.zeros(0, bool)
        attached = np.array([int(a) in att for a in self.atoms], dtype=bool)
        fatt = np.zeros(len(frags), bool)
        for k in range(len(frags)):
            fatt[k] = bool(attached[label == k].any())
        bob_contact = int(self.bob_touches(x))
        if bob_contact and self.t_impact is None:
            self.t_impact = t
        # main fragment: the largest (ties: lowest atom id); its reference is the release state
        main = max(frags, key=lambda g: (len(g), -g[0])) if frags else []
        mm = np.nonzero(np.isin(self.atom, main))[0]
        yaw = slide = height = 0.0
        if len(mm):
            height = float(np.ptp(x[mm, 2]))
            yaw = _yaw_deg(self.x0[mm], x[mm])
            slide = float(np.linalg.norm(x[mm, :2].mean(0) - self.x0[mm, :2].mean(0)))
        fd = 0.0
        if len(self.found_masses):
            fd = float(np.linalg.norm(x[self.found_masses] - self.x0[self.found_masses], axis=1).max())
        e = sim.energy()
        self.times.append(t)
        self.own_grounded.append(aon)
        self.labels.append(label)
        self.grounded.append(grounded)
        self.speed.append(aspeed)
        self.attached.append(attached)
        row = {
            "frame": frame, "t": t, "kinetic": e["kinetic"], "potential": e["potential"], "total": e["total"],
            "broken_links": sim.broken_links(), "fragments": len(frags), "attached_atoms": int(attached.sum()),
            "grounded_fragments": int(fgr.sum()), "airborne_fragments": int((~fgr & ~fatt).sum()),
            "max_speed": float(sp[self.mobile_mask].max()) if self.mobile_mask.any() else 0.0,
            "bob_contact": bob_contact, "main_fragment_atoms": len(main), "main_yaw_deg": yaw,
            "main_slide_m": slide, "main_height_m": height, "foundation_displacement_m": fd,
        }
        self.last = {"frags": frags, "att": att, "main": main}
        return row

    # ---------------------------------------------------------------- outcomes
    def outcomes(self, rows: list) -> dict:
        out: dict = {"t_impact": self.t_impact}
        if not rows:
            return out
        T = np.array(self.times)
        G = np.array(self.grounded) if self.grounded else np.zeros((0, 0), bool)
        S = np.array(self.speed) if self.speed else np.zeros((0, 0))
        A = np.array(self.attached) if self.attached else np.zeros((0, 0), bool)
        t_imp = self.t_impact if self.t_impact is not None else 0.0
        k_imp = int(np.searchsorted(T, t_imp))
        # first post-impact landing: an atom whose fragment touches the ground now, detached,
        # and which was airborne or still attached at the previous frame
        k_land = None
        for k in range(max(k_imp, 1), len(T)):
            new = G[k] & ~A[k] & (~G[k - 1] | A[k - 1])
            if new.any():
                k_land = k
                break
        out["t_first_landing"] = None if k_land is None else float(T[k_land])
        k_after = int(np.searchsorted(T, t_imp + self.impact_window - 1e-9))
        out["impact_window_s"] = self.impact_window
        if self.t_impact is None:
            out["fragments_after_impact"] = None
        else:
            out["fragments_after_impact"] = rows[min(k_after, len(rows) - 1)]["fragments"]
        frags = self.last.get("frags", [])
        att = self.last.get("att", set())
        own = np.array(self.own_grounded) if self.own_grounded else np.zeros((0, 0), bool)
        landings = []
        for g in frags:
            idx = np.array([self.atom_index[int(a)] for a in g if int(a) in self.atom_index], dtype=np.int64)
            if not len(idx) or any(int(a) in att for a in g):
                continue
            # the fragment's own masses: on the ground at each frame; landing = first frame after
            # the impact where they touch the ground while they did not at the frame before
            gr = own[:, idx].any(axis=1)
            rec = {"atoms": [int(a) for a in g], "t_land": None, "t_rest": None, "rest_delay": None,
                   "on_ground_at_impact": bool(gr[min(k_imp, len(gr) - 1)]),
                   "on_ground_end": bool(gr[-1]),
                   "at_rest_end": bool(S[-1, idx].max() < self.rest_speed),
                   "speed_end": float(S[-1, idx].max())}
            for k in range(max(k_imp, 1), len(T)):
                if gr[k] and not gr[k - 1]:
                    rec["t_land"] = float(T[k])
                    slow = S[k:, idx].max(axis=1) < self.rest_speed
                    if slow.any():
                        kr = k + int(np.argmax(slow))
                        rec["t_rest"] = float(T[kr])
                        rec["rest_delay"] = float(T[kr] - T[k])
                    break
            rec["reached_ground"] = bool(rec["t_land"] is not None or rec["on_ground_at_impact"])
            landings.append(rec)
        out["landings"] = landings
        out["all_detached_landed"] = all(r["reached_ground"] for r in landings)
        lt = [r["t_land"] for r in landings if r["t_land"] is not None]
        out["t_all_landed"] = (max(lt) if lt else None) if out["all_detached_landed"] else None
        delays = [r["rest_delay"] for r in landings if r["t_land"] is not None]
        out["max_rest_delay"] = (max(d if d is not None else math.inf for d in delays) if delays else None)
        last = rows[-1]
        out["main_fragment_atoms"] = last["main_fragment_atoms"]
        out["main_yaw_deg"] = last["main_yaw_deg"]
        out["main_slide_m"] = last["main_slide_m"]
        out["main_height_m"] = last["main_height_m"]
        out["main_height_release_m"] = rows[0]["main_height_m"]
        out["max_abs_main_yaw_deg"] = float(max(abs(r["main_yaw_deg"]) for r in rows))
        out["foundation_max_displacement_m"] = float(max(r["foundation_displacement_m"] for r in rows))
        out["fragments_max"] = int(max(r["fragments"] for r in rows))
        return out


def _json_safe(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _csv_text(rows: list, columns: list) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.9g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


class _Render:
    """The optional rendering block: a Renderer + FrameWriter, or nothing (with one line saying why)."""

    def __init__(self, sim, cfg, out: Path, frames: bool, video: bool, log, frame_dir=None, start: int = 0):
        self.renderer = self.writer = None
        self.log = log
        self.frame_s = 0.0
        self.count = 0
        self.replayed = 0  # frames written before a resume, fed to the video again
        o = cfg.output
        try:
            from .render import Renderer, rendering_available
        except ImportError as e:
            log(f"rendering skipped: tcement.render is not installed ({e}); metrics are still written")
            return
        ok, msg = rendering_available()
        if not ok:
            log(f"rendering skipped: {msg}")
            return
        cam = o.camera.model_dump()
        cam = {k: v for k, v in cam.items() if v is not None}
        if "position" not in cam:
            cam = {"fov": o.camera.fov, **({"lookat": o.camera.lookat} if o.camera.lookat else {})}
        try:
            self.renderer = Renderer(sim, int(o.resolution[0]), int(o.resolution[1]), o.style, cam)
        except Exception as e:  # the renderer must never stop a run
            log(f"rendering skipped: {type(e).__name__}: {e}")
            self.renderer = None
            return
        if frames or video:
            try:
                from .video import FrameWriter

                self.writer = FrameWriter(out, fps=o.fps, video_name=f"{cfg.name}.mp4", frames=frames, video=video,
                                          frame_dir=frame_dir, start=start)
                self.replayed = int(start)
            except FileNotFoundError:  # resuming without the frames written before
                self.close(discard=True)
                raise
            except Exception as e:
                log(f"video/frames skipped: {type(e).__name__}: {e}")
                self.writer = None

    @property
    def active(self) -> bool:
        return self.renderer is not None

    def image(self, sim):
        if self.renderer is None:
            return None
        t0 = time.perf_counter()
        try:
            img = self.renderer.render(sim)
        except Exception as e:
            self.log(f"rendering stopped: {type(e).__name__}: {e}")
            self.close(discard=True)
            return None
        self.frame_s += time.perf_counter() - t0
        self.count += 1
        return img

    def add(self, sim) -> None:
        if self.writer is None:
            return
        img = self.image(sim)
        if img is None or self.writer is None:
            return
        try:
            self.writer.add(img)
        except Exception as e:
            self.log(f"frame writing stopped: {type(e).__name__}: {e}")
            self.close(discard=True)

    def flush(self) -> None:
        """Every frame given so far is on disk (before a checkpoint names it)."""
        if self.writer is not None:
            try:
                self.writer.flush()
            except Exception as e:
                self.log(f"frame writing stopped: {type(e).__name__}: {e}")
                self.close(discard=True)

    def close(self, discard: bool = False) -> None:
        if self.writer is not None:
            try:
                self.writer.close(discard=discard) if discard else self.writer.close()
            except Exception as e:
                self.log(f"video writer: {type(e).__name__}: {e}")
            self.writer = None
        if self.renderer is not None:
            try:
                self.renderer.close()
            except Exception:
                pass
            self.renderer = None


def _fsync_replace(tmp: Path, path: Path) -> None:
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _save_npz(path: Path, arrays: dict) -> None:
    """np.savez to a temporary name, fsync, rename: a reader sees the old file or the new one."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
        _fsync_replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _json_dumps_exact(obj) -> str:
    """JSON with floats written exactly (repr round-trips) and NaN/inf kept: checkpoint metadata."""
    return json.dumps(obj, default=lambda o: o.item() if isinstance(o, np.generic) else list(o))


def load_checkpoint(out_dir) -> tuple[dict, dict, dict]:
    """The checkpoint of the run in ``out_dir``: (metadata, simulation snapshot, tracker arrays).
    Raises NoCheckpoint (a one-line reason) when there is none or it cannot be read."""
    out = Path(out_dir)
    path = out / CHECKPOINT_DIR / CHECKPOINT_FILE
    if not out.is_dir():
        raise NoCheckpoint(f"{out}: no such run folder to resume")
    if not path.is_file():
        done = (out / "summary.json").is_file()
        why = ("the run there finished (its checkpoint is removed at a good end)" if done else
               "no checkpoint was written yet (the first comes after output.checkpoint_every frames) or "
               "checkpoints were off")
        raise NoCheckpoint(f"{out}: nothing to resume: {why}; start it again with --force")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data.pop("__meta__")))
    except Exception as e:
        raise NoCheckpoint(f"{path}: unreadable checkpoint ({type(e).__name__}: {e})") from None
    if meta.get("version") != CHECKPOINT_VERSION:
        raise NoCheckpoint(f"{path}: checkpoint format {meta.get('version')!r}, this tcement reads "
                           f"{CHECKPOINT_VERSION}")
    sim = {k[4:]: v for k, v in data.items() if k.startswith("sim.")}
    trk = {k[4:]: v for k, v in data.items() if k.startswith("trk.")}
    return meta, sim, trk


def run(cfg, out_dir=None, force: bool = False, render: bool = True, frames: bool | None = None,
        video: bool | None = None, still_at: float | None = None, arch: str | None = None,
        progress: bool | None = None, log=None, checkpoint_every: int | None = None) -> dict:
    """Run ``cfg`` headless and write its outputs into ``out_dir`` (default ``renders/<name>/``).

    render: False skips rendering altogether; frames / video default to the config's output
    section. still_at (s since release): stop there and write ``still_<t>.png`` (no video, no
    checkpoint). checkpoint_every (frames; default ``output.checkpoint_every``, 0 = off): save
    the run's state to ``checkpoint/`` so :func:`resume` can continue it. progress: a tqdm bar
    (default: only when stdout is a terminal). log: one-line messages (default: print to
    stderr). Returns the summary dict (also written to summary.json). Raises OutputExists,
    ConfigError, ValueError (engine), SimulationBlowUp (after writing what was measured),
    RunInterrupted (Ctrl-C / SIGTERM; the checkpoint stays)."""
    from . import __version__
    from .config import dump_config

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
            "arch": arch or s.arch, "checkpoint_every": every}
    return _execute(cfg, out, plan, progress, log)


def resume(out_dir, progress: bool | None = None, log=None, cfg=None) -> dict:
    """Continue the run whose outputs are in ``out_dir`` from its last checkpoint, with the
    config, options and backend it was started with. The outputs are those an uninterrupted
    run writes (summary.json differs only in ``RUN_DEPENDENT_KEYS``). ``cfg``: optionally the
    config the caller expects; it must resolve to the checkpoint's. Raises NoCheckpoint."""
    import yaml

    from . import __version__
    from .config import ConfigError, dump_config, parse_config

    out = Path(out_dir)
    meta, snap, trk = load_checkpoint(out)
    if meta.get("tcement_version") != __version__:
        raise NoCheckpoint(f"{out}: the checkpoint was written by tcement {meta.get('tcement_version')}, this is "
                           f"{__version__}: resuming could not reproduce the run")
    saved = parse_config(yaml.safe_load(meta["config"]), source=meta.get("source") or str(out))
    if cfg is not None and dump_config(cfg) != meta["config"]:
        raise ConfigError(f"{getattr(cfg, '_source', '<config>')}: differs from the config of the run in {out} "
                          "(resume without CONFIG, or start a new run)")
    return _execute(saved, out, meta["plan"], progress, log, checkpoint=(meta, snap, trk))


def _execute(cfg, out: Path, plan: dict, progress, log, checkpoint=None) -> dict:
    from . import __version__
    from .config import dump_config
    from .scenes import build_scene

    if log is None:
        def log(msg):
            print(msg, file=sys.stderr, flush=True)
    o = cfg.output
    s = cfg.simulation
    render, frames, video = plan["render"], plan["frames"], plan["video"]
    still_at, arch, every = plan["still_at"], plan["arch"], plan["checkpoint_every"]
    t_start = time.perf_counter()
    sim = build_scene(cfg, arch=arch)
    build_s = time.perf_counter() - t_start
    info = sim.scene
    steps_per_frame = max(1, int(round(1.0 / (o.fps * s.dt))))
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
    frame_dt = steps_per_frame * s.dt
    end_t = s.duration if still_at is None else min(s.duration, still_at)
    nframes = int(math.ceil(end_t / frame_dt - 1e-9))
    tracker = Tracker(sim)
    want_images = render and (frames or video or still_at is not None)
    renderer = None
    if want_images:
        renderer = _Render(sim, cfg, out, frames or frame_dir is not None, video, log, frame_dir=frame_dir,
                           start=first if checkpoint is not None else 0)
    if render and renderer is None and not (frames or video):
        log("rendering off (output.frames and output.video are false)")
    if checkpoint is not None:
        sim.set_state(snap)
        tracker.set_state(trk, meta["tracker"])
        rows = meta["rows"]
        log(f"resuming {cfg.name} at frame {first} of {nframes} (t = {rows[-1]['t']:.4g} s)")
    else:
        rows = [tracker.measure(0)]
        if renderer is not None:
            renderer.add(sim)
    steps0 = int(meta["steps0"]) if checkpoint is not None else sim.steps

    def save_checkpoint(frame: int) -> None:
        if renderer is not None:
            renderer.flush()
        t_arrays, t_data = tracker.get_state()
        meta_out = {"version": CHECKPOINT_VERSION, "tcement_version": __version__, "config": dump_config(cfg),
                    "source": cfg._source, "plan": plan, "frame": frame, "nframes": nframes,
                    "steps_per_frame": steps_per_frame, "steps0": steps0, "rows": rows, "tracker": t_data,
                    "seed": s.seed}
        arrays = {"__meta__": np.array(_json_dumps_exact(meta_out))}
        arrays.update({f"sim.{k}": v for k, v in sim.get_state().items()})
        arrays.update({f"trk.{k}": v for k, v in t_arrays.items()})
        (out / CHECKPOINT_DIR).mkdir(exist_ok=True)
        _save_npz(out / CHECKPOINT_DIR / CHECKPOINT_FILE, arrays)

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
            tracker.advance(steps_per_frame)
            rows.append(tracker.measure(f))
            if renderer is not None:
                renderer.add(sim)
            if every and f % every == 0 and f < nframes:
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
        img = renderer.image(sim)
        if img is not None:
            from .video import write_png

            still_path = out / f"still_{rows[-1]['t']:.3f}.png"
            write_png(still_path, img)
    if renderer is not None:
        renderer.close(discard=error is not None)
    wall = time.perf_counter() - t_start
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
                                                         "atom_j", "level", "x", "y", "z"]))
    _atomic_write(out / "metrics.csv", _csv_text(rows, METRIC_COLUMNS))
    final = sim.get_state()
    final["positions"] = sim.positions()
    final["previous_positions"] = sim.previous_positions()
    final["time"] = np.array(sim.time)
    _save_npz(out / "state_final.npz", final)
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
        "fps": o.fps,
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
        "broken_links": int(sim.broken_links()),
        "fragments_final": rows[-1]["fragments"],
        "fragment_sizes_final": sorted((len(g) for g in tracker.last.get("frags", [])), reverse=True),
        "attached_atoms_final": rows[-1]["attached_atoms"],
        "t_first_break": (breaks[0]["t"] if breaks else None),
        "energy_final": {k: float(v) for k, v in sim.energy().items()},
        "grid": stats,
        "rendered_frames": (renderer.count + renderer.replayed) if renderer is not None else 0,
        "render_time_s": renderer.frame_s if renderer is not None else 0.0,
        "still": str(still_path) if still_path else None,
        "error": None if error is None else f"{type(error).__name__}: {error}",
    }
    summary.update(tracker.outcomes(rows))
    _atomic_write(out / "summary.json", json.dumps(_json_safe(summary), indent=2) + "\n")
    if o.plots and len(rows) > 1:
        try:
            from .plots import plot_metrics

            plot_metrics(rows, out, title=cfg.name)
        except ImportError:
            pass
        except Exception as e:
            log(f"plots skipped: {type(e).__name__}: {e}")
    sim.close()
    if error is not None:
        log(f"the run stopped at frame {len(rows) - 1} of {nframes}; what was measured until then is in {out}")
        raise error
    if (out / CHECKPOINT_DIR).exists():
        shutil.rmtree(out / CHECKPOINT_DIR)
    summary["out_dir"] = str(out)
    return summary
