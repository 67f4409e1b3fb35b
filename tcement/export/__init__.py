"""Exports of a run's ``trajectory.h5`` to the formats other tools open (``tcement export``).

* :func:`export_usd`: a USD stage for Blender, Houdini, usdview (needs ``usd-core``);
* :func:`export_vtk`: ``.vtp`` per frame and a ``.pvd`` series for ParaView (needs ``vtk``);
* :func:`export_xyz`: extended XYZ for OVITO and ASE (no extra package);
* :func:`export_obj`: one frame's fragments as a Wavefront OBJ + MTL for Blender, MeshLab,
  trimesh (no extra package; ``frame`` = a time in s, default the last frame).

Each takes the run folder, ``out`` (default ``RUN_DIR/export/<name>.usd``, ``<name>_vtk/``,
``<name>.xyz``), ``frames`` (``"A:B:S"``, a slice, or None for every frame) and ``force``
(replace an existing output), and returns the path written. The output appears under its name
only once complete. ``usd-core`` and ``vtk`` come with the optional extra ``export``
(``pip install 'tcement[export]'``) and are imported only when their format is asked for.
Bad input raises :class:`ExportError` (a one-line message).
"""

from __future__ import annotations

from pathlib import Path

from .errors import ExportError, require
from .files import check_free, destination, discard, publish, temporary
from .source import Trajectory, open_trajectory, parse_frames

__all__ = ["export", "export_usd", "export_vtk", "export_xyz", "export_obj", "ExportError", "FORMATS",
           "open_trajectory", "parse_frames", "Trajectory"]

FORMATS = ("usd", "vtk", "xyz", "obj")


def export(run_dir, to: str, out=None, frames=None, force: bool = False, points: bool = False,
           frame: float | None = None) -> Path:
    """Export the trajectory of ``run_dir`` to format ``to`` ("usd", "vtk", "xyz" or "obj"); see the
    module docstring for the other arguments. points: USD only, masses as Points (not Meshes).
    frame: obj only, the time (s since the release) of the frame written (the nearest one;
    default the last)."""
    if to not in FORMATS:
        raise ExportError(f"--to {to!r}: unknown format; choose one of {', '.join(FORMATS)}")
    if points and to != "usd":
        raise ExportError("--points is an option of --to usd only")
    if to == "obj" and frames is not None:
        raise ExportError("--to obj writes one frame: choose it with --frame T (s after the release), not --frames")
    if to != "obj" and frame is not None:
        raise ExportError(f"--frame T is an option of --to obj (one frame); --to {to} takes --frames A:B:S")
    if to in ("usd", "vtk"):
        require(to)  # before anything is opened or written
    with open_trajectory(run_dir) as traj:
        if to == "obj":
            return _export_obj(traj, run_dir, out, frame, force)
        idx = parse_frames(frames, traj.n_frames)
        run_dir = Path(run_dir)
        base = run_dir if run_dir.is_dir() else run_dir.parent
        dest = destination(base, to, traj.name, out)
        if to == "usd" and dest.suffix not in (".usd", ".usda", ".usdc"):
            raise ExportError(f"--out {dest}: a USD file ends in .usd, .usdc or .usda")
        check_free(dest, force, folder=(to == "vtk"))
        tmp = temporary(dest)
        try:
            if to == "usd":
                from .usd import write_usd

                write_usd(traj, idx, tmp, points=points)
            elif to == "vtk":
                from .vtk import write_vtk

                write_vtk(traj, idx, tmp)
            else:
                from .xyz import write_xyz

                write_xyz(traj, idx, tmp)
            publish(tmp, dest)
        except BaseException:
            discard(tmp)
            raise
    return dest


def _export_obj(traj, run_dir, out, frame, force: bool) -> Path:
    """The OBJ and its MTL (beside it, same stem), both written under temporary names first."""
    from .obj import write_obj

    k = traj.n_frames - 1 if frame is None else traj.frame_at(frame)
    run_dir = Path(run_dir)
    base = run_dir if run_dir.is_dir() else run_dir.parent
    dest = Path(out) if out is not None else base / "export" / f"{traj.name}_{k:05d}.obj"
    if dest.suffix.lower() != ".obj":
        raise ExportError(f"--out {dest}: an OBJ file ends in .obj (its materials go beside it in .mtl)")
    mtl = dest.with_suffix(".mtl")
    check_free(dest, force, folder=False)
    check_free(mtl, force, folder=False)
    tmp, tmp_mtl = temporary(dest), temporary(mtl)
    try:
        write_obj(traj, k, tmp, tmp_mtl, names=(dest.name, mtl.name))
        publish(tmp_mtl, mtl)
        publish(tmp, dest)
    except BaseException:
        discard(tmp)
        discard(tmp_mtl)
        raise
    return dest


def export_obj(run_dir, out=None, frame: float | None = None, force: bool = False) -> Path:
    """OBJ + MTL of the fragments at time ``frame`` (s; default the last frame; see
    :mod:`tcement.export.obj`)."""
    return export(run_dir, "obj", out=out, frame=frame, force=force)


def export_usd(run_dir, out=None, frames=None, force: bool = False, points: bool = False) -> Path:
    """USD stage of the run in ``run_dir`` (see :mod:`tcement.export.usd`)."""
    return export(run_dir, "usd", out=out, frames=frames, force=force, points=points)


def export_vtk(run_dir, out=None, frames=None, force: bool = False) -> Path:
    """Folder with ``<name>.pvd`` and one ``.vtp`` per frame (see :mod:`tcement.export.vtk`)."""
    return export(run_dir, "vtk", out=out, frames=frames, force=force)


def export_xyz(run_dir, out=None, frames=None, force: bool = False) -> Path:
    """Extended XYZ file of every selected frame (see :mod:`tcement.export.xyz`)."""
    return export(run_dir, "xyz", out=out, frames=frames, force=force)
