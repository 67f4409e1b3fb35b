"""VTK for ParaView: one ``.vtp`` (XML PolyData, written by the ``vtk`` library) per selected
frame and a ``.pvd`` collection that plays them as a time series.

Each ``.vtp``: the points are the masses (the ground's hidden mass left out), the lines the links
intact at that frame (atom links, pendulum rod, unbroken cement). Point data: ``mass_id`` (index in
trajectory.h5), ``atom``, ``fragment`` (-1: support), ``speed`` (m/s), ``velocity`` (m/s). Cell
data: ``link_type`` (0 visco-elastic, 1 buffer, 2 visco-elastic buffer, 3 cement),
``cement_zone`` (1 compression, 2 cohesion, 3 repulsion at that frame; 0 for other links),
``cement_level`` and ``damage`` (fatigue damage of the link at that frame, 0 to 1). Times in the ``.pvd`` are seconds since the release.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..links import CEMENT
from .errors import require


def _zone(traj, x, links):
    from ..render.colors import cement_zone

    zone = np.zeros(len(links), np.int32)
    cem = traj.link_type[links] == CEMENT
    if cem.any():
        lc = links[cem]
        d = np.linalg.norm(x[traj.pairs[lc, 0]] - x[traj.pairs[lc, 1]], axis=1)
        zone[cem] = cement_zone(d, traj.link_rest[lc], traj.link_d_break[lc], traj.link_d_free[lc])
    return zone


def write_vtk(traj, frames, folder) -> None:
    """Write ``<name>.pvd`` and ``<name>_<frame>.vtp`` for the frames ``frames`` into ``folder``."""
    require("vtk")
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    show = np.nonzero(~traj.hidden)[0]
    new_index = np.full(len(traj.mass), -1, np.int64)
    new_index[show] = np.arange(len(show))
    vis_link = (new_index[traj.pairs[:, 0]] >= 0) & (new_index[traj.pairs[:, 1]] >= 0) if len(traj.pairs) else \
        np.zeros(0, bool)
    col = np.searchsorted(traj.atom_ids, traj.atom[show])
    entries = []

    def arr(a, name, deep=True):
        v = numpy_to_vtk(np.ascontiguousarray(a), deep=deep)
        v.SetName(name)
        return v

    for k in frames:
        fr = traj.frame(int(k))
        x = fr["positions"]
        links = np.nonzero(vis_link & traj.intact_at(fr["step"]))[0]
        pd = vtkPolyData()
        pts = vtkPoints()
        pts.SetData(numpy_to_vtk(np.ascontiguousarray(x[show]), deep=True))
        pd.SetPoints(pts)
        conn = new_index[traj.pairs[links]].reshape(-1).astype(np.int64)
        offsets = np.arange(0, 2 * len(links) + 1, 2, dtype=np.int64)
        cells = vtkCellArray()
        cells.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True), numpy_to_vtkIdTypeArray(conn, deep=True))
        pd.SetLines(cells)
        v = fr["velocities"][show]
        p = pd.GetPointData()
        p.AddArray(arr(show.astype(np.int32), "mass_id"))
        p.AddArray(arr(traj.atom[show].astype(np.int32), "atom"))
        p.AddArray(arr(fr["fragment"][col].astype(np.int32), "fragment"))
        p.AddArray(arr(np.linalg.norm(v.astype(np.float64), axis=1).astype(np.float32), "speed"))
        p.AddArray(arr(v, "velocity"))
        c = pd.GetCellData()
        c.AddArray(arr(traj.link_type[links].astype(np.int32), "link_type"))
        c.AddArray(arr(_zone(traj, x.astype(np.float64), links), "cement_zone"))
        c.AddArray(arr(traj.link_level[links].astype(np.int32), "cement_level"))
        c.AddArray(arr(np.asarray(fr["damage"], np.float32)[links], "damage"))
        name = f"{traj.name}_{int(k):05d}.vtp"
        w = vtkXMLPolyDataWriter()
        w.SetFileName(str(folder / name))
        w.SetInputData(pd)
        w.SetDataModeToAppended()
        w.SetCompressorTypeToZLib()
        if not w.Write():
            raise OSError(f"{folder / name}: vtk could not write the file")
        entries.append((fr["time"], name))
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, name in entries:
        lines.append(f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    (folder / f"{traj.name}.pvd").write_text("\n".join(lines), encoding="utf-8")
