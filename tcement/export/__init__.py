"""Exports of a run's ``trajectory.h5`` to the formats other tools open (``tcement export``).

* :func:`export_usd`: a USD stage for Blender, Houdini, usdview (needs ``usd-core``);
* :func:`export_vtk`: ``.vtp`` per frame and a ``.pvd`` series for ParaView (needs ``vtk``);
* :func:`export_xyz`: extended XYZ for OVITO and ASE (no extra package).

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

__all__ = ["export", "export_usd", "export_vtk", "export_xyz", "ExportError", "FORMATS", "open_trajectory",
           "parse_frames", "Trajectory"]

FORMATS = ("usd", "vtk", "xyz")


def export(run_dir, to: str, out=None, frames=None, force: bool = False, points: bool = False) -> Path:
    """Export the trajectory of ``run_dir`` to format ``to`` ("usd", "vtk" or "xyz"); see the
    module docstring for the other arguments. points: USD only, masses as Points (not Meshes)."""
    if to not in FORMATS:
        raise ExportError(f"--to {to!r}: unknown format; choose one of {', '.join(FORMATS)}")
    if points and to != "usd":
        raise ExportError("--points is an option of --to usd only")
    if to in ("usd", "vtk"):
        require(to)  # before anything is opened or written
    with open_trajectory(run_dir) as traj:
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


def export_usd(run_dir, out=None, frames=None, force: bool = False, points: bool = False) -> Path:
    """USD stage of the run in ``run_dir`` (see :mod:`tcement.export.usd`)."""
    return export(run_dir, "usd", out=out, frames=frames, force=force, points=points)


def export_vtk(run_dir, out=None, frames=None, force: bool = False) -> Path:
    """Folder with ``<name>.pvd`` and one ``.vtp`` per frame (see :mod:`tcement.export.vtk`)."""
    return export(run_dir, "vtk", out=out, frames=frames, force=force)


def export_xyz(run_dir, out=None, frames=None, force: bool = False) -> Path:
    """Extended XYZ file of every selected frame (see :mod:`tcement.export.xyz`)."""
    return export(run_dir, "xyz", out=out, frames=frames, force=force)
