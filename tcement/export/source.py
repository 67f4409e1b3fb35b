"""Reading a run's ``trajectory.h5`` for the exporters, and the ``--frames A:B:S`` selection."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..trajectory_format import (FRAME_LAYOUT, REQUIRED_FRAME_DATASETS, TRAJECTORY_FILE, TRAJECTORY_FORMAT,
                                 TRAJECTORY_VERSION)
from .errors import ExportError


def parse_frames(spec, n_frames: int) -> np.ndarray:
    """Frame indices from ``"A:B:S"`` (Python slice: B excluded, each part optional, ``"A"`` alone
    is one frame) within a trajectory of ``n_frames`` frames. None: every frame. Raises
    ExportError for a malformed spec or one reaching outside ``0..n_frames-1``."""
    if spec is None:
        return np.arange(n_frames)
    if isinstance(spec, slice):
        parts = [spec.start, spec.stop, spec.step]
        text = f"{spec.start}:{spec.stop}:{spec.step}"
    else:
        text = str(spec).strip()
        if not re.fullmatch(r"-?\d*(:-?\d*){0,2}", text) or text == "":
            raise ExportError(f"--frames {text!r}: expected A:B:S (frame numbers, B excluded, e.g. 0:50:5)")
        bits = text.split(":")
        parts = [int(b) if b not in ("", None) else None for b in bits]
        if len(parts) == 1:  # one frame
            parts = [parts[0], parts[0] + 1, 1]
        parts += [None] * (3 - len(parts))
    a, b, s = parts
    last = n_frames - 1
    if s is not None and s <= 0:
        raise ExportError(f"--frames {text!r}: the step must be >= 1")
    for v, what in ((a, "start"), (b, "end")):
        if v is not None and v < 0:
            raise ExportError(f"--frames {text!r}: the {what} must be >= 0 (the trajectory has frames 0..{last})")
    if a is not None and a > last:
        raise ExportError(f"--frames {text!r}: starts after the last frame of the trajectory (frames 0..{last})")
    if b is not None and b > n_frames:
        raise ExportError(f"--frames {text!r}: ends after the last frame of the trajectory (frames 0..{last}, "
                          f"so B <= {n_frames})")
    idx = np.arange(n_frames)[slice(a, b, s)]
    if not len(idx):
        raise ExportError(f"--frames {text!r}: selects no frame of the trajectory (frames 0..{last})")
    return idx


@dataclass
class Trajectory:
    """The constant part of a trajectory.h5 in memory; frames are read on demand with :meth:`frame`."""

    path: Path
    attrs: dict
    n_frames: int
    mass: np.ndarray
    atom: np.ndarray
    fixed: np.ndarray
    hidden: np.ndarray
    contact_radius: np.ndarray
    rest_position: np.ndarray
    atom_ids: np.ndarray
    atom_names: list
    atom_support: np.ndarray
    pairs: np.ndarray
    link_type: np.ndarray
    link_type_names: list
    link_level: np.ndarray
    link_rest: np.ndarray
    link_d_break: np.ndarray
    link_d_free: np.ndarray
    break_step: np.ndarray
    time: np.ndarray
    step: np.ndarray
    environment: dict
    _file: object = None

    @property
    def fps(self) -> float:
        return float(self.attrs["fps"])

    @property
    def name(self) -> str:
        return str(self.attrs.get("name", "run"))

    def frame(self, k: int) -> dict:
        """positions and velocities ((N, 3) float32, m and m/s), fragment of each atom ((A,)
        int32), fatigue damage of each link ((L,) float32, 0 to 1), time (s since release) and
        step of frame ``k``."""
        g = self._file["frames"]
        sizes = (len(self.mass), len(self.atom_ids), len(self.pairs))
        out, scalars = {}, {}
        for nm, (dtype, row_of, _) in FRAME_LAYOUT.items():
            if row_of(*sizes) == ():  # one number a frame: read whole at open (the field of its name)
                scalars[nm] = getattr(self, nm)[k].item()
                continue
            # a dataset of LATER_FRAME_DATASETS absent from an earlier file reads as zeros
            out[nm] = g[nm][k] if nm in g else np.zeros(row_of(*sizes), dtype)
        return dict(out, **scalars)

    def fragment_of_mass(self, frag_of_atom: np.ndarray) -> np.ndarray:
        """(N,) fragment id of each mass from the (A,) fragment of each atom (-1: support)."""
        col = np.searchsorted(self.atom_ids, self.atom)
        return np.asarray(frag_of_atom)[col]

    def fragment_colors(self, frag_of_atom: np.ndarray) -> np.ndarray:
        """(A, 3) colour of each atom: its fragment's lowest atom id in the palette (as the
        renderer's fragment colours); supports grey."""
        from ..render.colors import FIXED_COLOR, PALETTE

        frag_of_atom = np.asarray(frag_of_atom)
        out = np.tile(FIXED_COLOR, (len(frag_of_atom), 1))
        for f in np.unique(frag_of_atom[frag_of_atom >= 0]):
            sel = frag_of_atom == f
            out[sel] = PALETTE[int(self.atom_ids[sel].min()) % len(PALETTE)]
        return out

    def frame_at(self, t: float) -> int:
        """The frame whose time (s since the release) is nearest to ``t`` (the earlier of two);
        ExportError for a time outside the trajectory."""
        lo, hi = float(self.time[0]), float(self.time[-1])
        step = float(np.median(np.diff(self.time))) if self.n_frames > 1 else 0.0
        if not (isinstance(t, (int, float)) and math.isfinite(t)) or t < lo - 0.5 * step or t > hi + 0.5 * step:
            raise ExportError(f"--frame {t!r}: the trajectory holds {lo:.3g} to {hi:.3g} s (frames 0..{self.n_frames - 1})")
        return int(np.argmin(np.abs(self.time - float(t))))

    def intact_at(self, step: int) -> np.ndarray:
        """(L,) True for the links not broken by ``step``."""
        return (self.break_step < 0) | (self.break_step > step)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_trajectory(run_dir) -> Trajectory:
    """The trajectory of the run folder ``run_dir`` (or a trajectory.h5 path). Raises ExportError
    (one line) when the folder has none or it cannot be read."""
    p = Path(run_dir)
    path = p / TRAJECTORY_FILE if p.is_dir() else p
    if not p.exists():
        raise ExportError(f"{p}: no such run folder")
    if not path.is_file():
        raise ExportError(f"{p}: no {TRAJECTORY_FILE} in this run folder; run it with --trajectory "
                          "(or output.trajectory: true) to record one")
    try:
        import h5py

        f = h5py.File(path, "r")
    except ImportError:
        raise ExportError("reading trajectory.h5 needs h5py (a dependency of tcement: pip install -e .)") from None
    except OSError as e:
        raise ExportError(f"{path}: cannot be opened as HDF5 ({e})") from None
    try:
        a = dict(f.attrs)
        if a.get("format") != TRAJECTORY_FORMAT:
            raise ExportError(f"{path}: not a tcement trajectory (format {a.get('format')!r})")
        if int(a.get("version", 0)) != TRAJECTORY_VERSION:
            raise ExportError(f"{path}: trajectory format version {a.get('version')!r}, this tcement reads "
                              f"{TRAJECTORY_VERSION}")
        n = int(a["n_frames"])
        n = min(n, *(f["frames"][k].shape[0] for k in REQUIRED_FRAME_DATASETS))
        if n < 1:
            raise ExportError(f"{path}: the trajectory holds no frame")
        m, at, lk = f["masses"], f["atoms"], f["links"]
        names = [x.decode() if isinstance(x, bytes) else str(x) for x in at["name"][...]]
        t = Trajectory(
            path=path, attrs=a, n_frames=n, mass=m["mass"][...], atom=m["atom"][...].astype(np.int64),
            fixed=m["fixed"][...].astype(bool), hidden=m["hidden"][...].astype(bool),
            contact_radius=m["contact_radius"][...], rest_position=m["rest_position"][...],
            atom_ids=at["id"][...].astype(np.int64), atom_names=names, atom_support=at["support"][...].astype(bool),
            pairs=lk["pairs"][...].astype(np.int64), link_type=lk["type"][...].astype(np.int64),
            link_type_names=json.loads(lk["type"].attrs.get("names", "[]")), link_level=lk["level"][...],
            link_rest=lk["rest"][...], link_d_break=lk["d_break"][...], link_d_free=lk["d_free"][...],
            break_step=lk["break_step"][...].astype(np.int64), environment=dict(f["environment"].attrs), _file=f,
            **{nm: f["frames"][nm][:n].astype(dtype) for nm, (dtype, row_of, _) in FRAME_LAYOUT.items()
               if row_of(0, 0, 0) == ()})  # the numbers of every frame: time, step
    except ExportError:
        f.close()
        raise
    except (KeyError, OSError, ValueError, TypeError) as e:
        f.close()
        raise ExportError(f"{path}: unreadable trajectory ({type(e).__name__}: {e})") from None
    return t
