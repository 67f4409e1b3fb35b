"""The files of a run folder: preparing it, atomic writes, the CSV/JSON helpers and the checkpoint
(saved and loaded)."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np

OUTPUT_NAMES = ("metrics.csv", "summary.json", "breaks.csv", "config.resolved.yaml", "state_final.npz",
                "trajectory.h5")

#: Keys of summary.json that say how the run went on this machine (timings, resuming), not what
#: was simulated: everything else is identical between an uninterrupted and a resumed run.
RUN_DEPENDENT_KEYS = ("build_time_s", "sim_wall_s", "wall_time_s", "steps_per_s", "render_time_s",
                      "resumed_from_frame", "out_dir", "execution", "trajectory_time_s", "timings", "stepping")

CHECKPOINT_DIR = "checkpoint"
CHECKPOINT_FILE = "state.npz"
# 2: damped-link lengths and the contact grid; 3: summed Verlet (anchor, offset, D); 4: the
# camera's ground patch; 5: the fatigue counter (link_damage, link_cycle); 6: the environment
# (ground, foundations, contacts) in the state's fingerprint
CHECKPOINT_VERSION = 6


class OutputExists(FileExistsError):
    """The output folder exists and is not empty (use --force)."""


class NoCheckpoint(FileNotFoundError):
    """``--resume DIR``: DIR holds no checkpoint to continue from."""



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
    run writes are removed: frames/, plots/, checkpoint/, export/, *.mp4 and the data files)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputExists(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise OutputExists(f"{out}: the output folder exists and is not empty; use --force to overwrite "
                               "it or --out DIR for another one")
        for name in OUTPUT_NAMES:
            (out / name).unlink(missing_ok=True)
        for sub in ("frames", "plots", CHECKPOINT_DIR, "export"):  # export/: made from the old trajectory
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
    """CSV of ``rows`` (dicts) under ``columns``; a row key that is not a column is an error (a
    measure added to a row but not to its column list would otherwise vanish from the file)."""
    known = set(columns)
    for n, r in enumerate(rows):
        extra = [k for k in r if k not in known]
        if extra:
            raise ValueError(f"CSV row {n} has keys that are not columns: {', '.join(map(str, extra))} "
                             f"(columns: {', '.join(columns)})")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.9g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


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


def save_checkpoint_files(out_dir, meta: dict, sim_state: dict, tracker_arrays: dict) -> None:
    """Write ``out_dir/checkpoint/state.npz``: ``meta`` (JSON, floats exact) with the simulation
    snapshot (``sim.*``) and the tracker's arrays (``trk.*``), atomically."""
    out = Path(out_dir)
    arrays = {"__meta__": np.array(_json_dumps_exact(meta))}
    arrays.update({f"sim.{k}": v for k, v in sim_state.items()})
    arrays.update({f"trk.{k}": v for k, v in tracker_arrays.items()})
    (out / CHECKPOINT_DIR).mkdir(exist_ok=True)
    _save_npz(out / CHECKPOINT_DIR / CHECKPOINT_FILE, arrays)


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
        raise NoCheckpoint(f"{path}: checkpoint format {meta.get('version')!r} was written by another version of "
                           f"tcement (this one reads format {CHECKPOINT_VERSION}); start the run again with --force")
    sim = {k[4:]: v for k, v in data.items() if k.startswith("sim.")}
    trk = {k[4:]: v for k, v in data.items() if k.startswith("trk.")}
    return meta, sim, trk


