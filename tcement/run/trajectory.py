"""``trajectory.h5``: the motion of a run, frame by frame, in HDF5 (h5py), written as the run goes.

The file's layout (datasets, dtypes, units, the format name and version) is declared in
:mod:`tcement.trajectory_format`, which the exporters read too.

The file is flushed after every frame, so a killed run leaves it readable up to its last flushed
frame (``n_frames``); ``tcement run --resume`` cuts it back to the checkpoint's frame and goes on,
giving the same datasets as an uninterrupted run.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..trajectory_format import (FRAME_DATASETS, FRAME_LAYOUT, TRAJECTORY_FILE,  # noqa: F401
                                 TRAJECTORY_FORMAT, TRAJECTORY_VERSION)

__all__ = ["TRAJECTORY_FILE", "TRAJECTORY_FORMAT", "TRAJECTORY_VERSION", "TrajectoryWriter", "TrajectoryError"]

#: gzip level of the per-frame arrays (1: the fastest; with the shuffle filter the hexa wall's
#: float32 positions and velocities shrink by about 1.2x, any gzip reader opens them).
GZIP_LEVEL = 1


class TrajectoryError(ValueError):
    """trajectory.h5 cannot be written or continued (one-line reason; the CLI exits 2)."""


def _h5py():
    try:
        import h5py
    except ImportError:
        raise TrajectoryError("output.trajectory needs h5py: pip install h5py (it is a dependency of "
                              "tcement; reinstall with `pip install -e .`)") from None
    return h5py


def _contact_radii(sim) -> np.ndarray:
    b = sim.builder
    n = int(sim.mass_count)
    c = getattr(b, "collisions", None)
    if c is None:
        return np.zeros(n)
    return np.asarray(b.radii(float(c.radius)), dtype=np.float64).reshape(n)


class TrajectoryWriter:
    """Appends one frame at a time to ``path`` and flushes it. Make it with :meth:`create` (a new
    run) or :meth:`reopen` (``--resume``: the file cut back to ``frames`` frames)."""

    def __init__(self, f, sim, atom_ids: np.ndarray):
        self.f = f
        self.sim = sim
        self.atom_ids = atom_ids
        self._breaks_seen = -1
        self.write_s = 0.0

    # ------------------------------------------------------------------ opening
    @classmethod
    def create(cls, path, sim, cfg, steps_per_frame: int, version: str) -> "TrajectoryWriter":
        """A new ``path`` with the run's constant data (see the module docstring) and no frame."""
        h5py = _h5py()
        path = Path(path)
        m = sim.model.np
        table = sim.model.links
        n = int(sim.mass_count)
        nl = int(table.count)
        atom = np.asarray(m["atom"], dtype=np.int64)
        ids = np.unique(atom)
        b = sim.builder
        info = sim.scene
        f = h5py.File(path, "w")
        try:
            a = f.attrs
            a["format"] = TRAJECTORY_FORMAT
            a["version"] = TRAJECTORY_VERSION
            a["name"] = cfg.name
            a["tcement_version"] = version
            a["fps"] = float(cfg.output.fps)
            a["dt"] = float(cfg.simulation.dt)
            a["steps_per_frame"] = int(steps_per_frame)
            a["t_release"] = float(info.release_time)
            a["n_frames"] = 0
            a["complete"] = False
            a["up_axis"] = "z"
            a["units"] = "length m, time s, mass kg, velocity m/s"
            g = f.create_group("masses")
            g["mass"] = np.asarray(m["mass"], dtype=np.float64)
            g["atom"] = atom.astype(np.int32)
            g["fixed"] = np.asarray(m["fixed"], dtype=np.uint8)
            hidden = np.zeros(n, np.uint8)
            for h in getattr(b, "hidden_masses", []) or []:
                hidden[np.asarray(h, dtype=np.int64)] = 1
            g["hidden"] = hidden
            g["contact_radius"] = _contact_radii(sim)
            rest = np.asarray(b.positions(), dtype=np.float64)
            g["rest_position"] = rest if rest.shape == (n, 3) else sim.positions()
            g = f.create_group("atoms")
            g["id"] = ids.astype(np.int32)
            names = getattr(b, "atom_names", {}) or {}
            g.create_dataset("name", data=[names.get(int(i), "") for i in ids], dtype=h5py.string_dtype())
            sup = set(int(x) for x in sim.support_atoms())
            g["support"] = np.array([int(i) in sup for i in ids], dtype=np.uint8)
            g = f.create_group("links")
            from ..links import TYPE_NAMES

            g["pairs"] = (table.pairs if nl else np.zeros((0, 2))).astype(np.int32)
            d = g.create_dataset("type", data=np.asarray(table.type, dtype=np.int8).reshape(nl))
            d.attrs["names"] = json.dumps([TYPE_NAMES[k] for k in sorted(TYPE_NAMES)])
            g["level"] = np.asarray(table.level, dtype=np.int32).reshape(nl)
            g["rest"] = np.asarray(table.rest, dtype=np.float64).reshape(nl)
            g["d_break"] = np.asarray(table.dbreak, dtype=np.float64).reshape(nl)
            g["d_free"] = np.asarray(table.dfree, dtype=np.float64).reshape(nl)
            g["break_step"] = np.full(nl, -1, np.int64)
            g = f.create_group("frames")
            ck = dict(compression="gzip", compression_opts=GZIP_LEVEL, shuffle=True)
            for nm, (dtype, row_of, packed) in FRAME_LAYOUT.items():
                row = row_of(n, len(ids), nl)
                # a compressed dataset is chunked one frame a chunk; the scalars 1024 frames a chunk
                chunks = (1, *(max(v, 1) for v in row)) if packed else (1024, *row)
                g.create_dataset(nm, shape=(0, *row), maxshape=(None, *row), dtype=dtype, chunks=chunks,
                                 **(ck if packed else {}))
            e = f.create_group("environment").attrs
            gr = getattr(b, "ground", None)
            if gr is not None:
                e["ground_height"] = float(gr.height)
                e["ground_radius"] = float(gr.radius) if gr.radius is not None else -1.0
            pend = getattr(b, "pendulum", None)
            e["pendulum_pivot"] = int(pend[0]) if pend else -1
            e["pendulum_bob"] = int(pend[1]) if pend else -1
            e["bob_radius"] = float(info.bob_radius) if pend else 0.0
            f.flush()
        except BaseException:
            f.close()
            path.unlink(missing_ok=True)
            raise
        return cls(f, sim, ids)

    @classmethod
    def reopen(cls, path, sim, frames: int) -> "TrajectoryWriter":
        """The trajectory of a run being resumed, cut back to its first ``frames`` frames (those up
        to the checkpoint) and its break steps set again from the restored simulation."""
        h5py = _h5py()
        path = Path(path)
        try:
            f = h5py.File(path, "r+")
        except (OSError, FileNotFoundError) as e:
            raise TrajectoryError(f"{path}: cannot continue the trajectory of this run ({e}); start the run "
                                  "again with --force") from None
        try:
            g = f["frames"]
            names = tuple(nm for nm in FRAME_DATASETS if nm in g)  # earlier files lack LATER_FRAME_DATASETS
            # frames on disk: n_frames, unless a dataset holds fewer (a file cut or copied short)
            have = min(int(f.attrs.get("n_frames", -1)), *(g[nm].shape[0] for nm in names))
            n = int(sim.mass_count)
            pos = g["positions"]
            if f.attrs.get("format") != TRAJECTORY_FORMAT or pos.shape[1] != n or have < frames:
                raise TrajectoryError(f"{path}: holds {have} frames of {pos.shape[1]} masses, the checkpoint "
                                      f"needs {frames} frames of {n}; start the run again with --force")
            for nm in names:
                g[nm].resize(frames, axis=0)
            f.attrs["n_frames"] = frames
            f.attrs["complete"] = False
            ids = np.asarray(f["atoms/id"][...], dtype=np.int64)
            w = cls(f, sim, ids)
            w._write_breaks()
            f.flush()
        except TrajectoryError:
            f.close()
            raise
        except (KeyError, OSError, ValueError) as e:
            f.close()
            raise TrajectoryError(f"{path}: unreadable trajectory ({type(e).__name__}: {e}); start the run "
                                  "again with --force") from None
        return w

    # ------------------------------------------------------------------ writing
    def _write_breaks(self) -> None:
        nl = int(self.sim.model.nl)
        if nl:
            bs = self.sim.state.break_steps(nl).astype(np.int64)
            self.f["links/break_step"][...] = bs

    def labels_of(self, atoms: np.ndarray, labels: np.ndarray) -> np.ndarray:
        """The /frames/fragment row from the fragment label of each of ``atoms`` (sorted atom ids,
        as :class:`tcement.run.outcome.Tracker` keeps them): -1 for the file's other atoms."""
        out = np.full(len(self.atom_ids), -1, np.int32)
        if len(atoms):
            out[np.searchsorted(self.atom_ids, np.asarray(atoms, dtype=np.int64))] = labels
        return out

    def add(self, t: float, step: int, x: np.ndarray, v: np.ndarray, label: np.ndarray, broken: int) -> None:
        """Append one frame: time (s since release), step, positions and velocities ((N, 3), m and
        m/s), the fragment of each atom (the /frames/fragment row: :meth:`labels_of` makes it from
        the tracker's labels, so fragments are found once a frame) and the count of broken links
        (the break steps are read again only when it changed). Flushed before returning."""
        t0 = time.perf_counter()
        g = self.f["frames"]
        k = int(g["time"].shape[0])
        for nm in FRAME_DATASETS:
            if nm in g:
                g[nm].resize(k + 1, axis=0)
        g["time"][k] = float(t)
        g["step"][k] = int(step)
        g["positions"][k] = np.asarray(x, dtype=np.float32)
        g["velocities"][k] = np.asarray(v, dtype=np.float32)
        g["fragment"][k] = label
        if "damage" in g:
            g["damage"][k] = np.asarray(self.sim.damages(), dtype=np.float32)
        if broken != self._breaks_seen:
            self._write_breaks()
            self._breaks_seen = broken
        self.f.attrs["n_frames"] = k + 1
        self.f.flush()
        self.write_s += time.perf_counter() - t0

    def close(self, complete: bool = False) -> None:
        """Close the file; ``complete``: the run ended (sets the ``complete`` attribute)."""
        if self.f is None:
            return
        try:
            if complete:
                self.f.attrs["complete"] = True
            self.f.flush()
        finally:
            self.f.close()
            self.f = None
