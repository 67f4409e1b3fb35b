"""Wavefront OBJ of one frame (``tcement export RUN --to obj [--frame T]``): the fragments as
meshes, for Blender, MeshLab or trimesh.

One ``.obj`` and its ``.mtl`` (named by ``mtllib``). Each fragment is one object
``o fragment_<k>`` with its own material ``fragment_<k>`` (``Kd``: the fragment's colour, the
palette entry of its lowest atom id, as the renderer's fragment colours), made of the surfaces of
its atoms: each atom's convex hull at rest (the surface the renderer's solid style draws),
deforming with its masses at that frame, outward facing for a volume. Positions in metres, z up.
Atoms with no surface (a lineic helix, fewer than three masses) and supports (the ground, the
pendulum, a hidden ceiling) are not written; the file's header counts what was left out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def fragment_meshes(traj, frame: int) -> tuple[list, int]:
    """([(fragment id, vertices (v, 3) float64 m, faces (f, 3) int, 0-based)] of ``frame`` by
    fragment id, the number of atoms left out (no surface))."""
    from ..render.geometry import atom_surface

    fr = traj.frame(int(frame))
    x = np.asarray(fr["positions"], dtype=np.float64)
    frag = np.asarray(fr["fragment"])
    out, skipped = [], 0
    for f in np.unique(frag[frag >= 0]):
        verts, faces, base = [], [], 0
        for c in np.nonzero(frag == f)[0]:
            ms = np.nonzero((traj.atom == traj.atom_ids[c]) & ~traj.hidden)[0]
            got = atom_surface(traj.rest_position[ms], traj.atom_names[c]) if len(ms) >= 3 else None
            if got is None:
                skipped += 1
                continue
            tris, _closed = got
            used = np.unique(tris)  # masses inside the hull are not vertices of the surface
            local = np.full(len(ms), -1, np.int64)
            local[used] = np.arange(len(used))
            verts.append(x[ms[used]])
            faces.append(local[tris] + base)
            base += len(used)
        if verts:
            out.append((int(f), np.concatenate(verts), np.concatenate(faces)))
    return out, skipped


def write_obj(traj, frame: int, path, mtl_path, names: tuple | None = None) -> None:
    """Write frame ``frame`` of ``traj`` to ``path`` (OBJ) and ``mtl_path`` (its materials).
    names: (OBJ name, MTL name) the files will have, when they are written under temporary names
    (default: those of ``path`` and ``mtl_path``); the OBJ names its MTL by it."""
    path, mtl_path = Path(path), Path(mtl_path)
    obj_name, mtl_name = names or (path.name, mtl_path.name)
    meshes, skipped = fragment_meshes(traj, frame)
    fr = traj.frame(int(frame))
    colors = traj.fragment_colors(fr["fragment"])
    frag = np.asarray(fr["fragment"])
    lines = [f"# tcement {traj.attrs.get('tcement_version', '')}: run {traj.name}, frame {int(frame)}, "
             f"t = {fr['time']:.6g} s after the release; metres, z up",
             f"# {len(meshes)} fragment{'' if len(meshes) == 1 else 's'}, one object and material each; {skipped} "
             f"atom{'' if skipped == 1 else 's'} without a surface left out",
             f"mtllib {mtl_name}"]
    mtl = [f"# materials of {obj_name}: the colour of each fragment"]
    n = 0
    for f, v, faces in meshes:
        kd = colors[int(np.nonzero(frag == f)[0][0])]
        mtl += [f"newmtl fragment_{f}", f"Kd {kd[0]:.4f} {kd[1]:.4f} {kd[2]:.4f}", "Ka 0.0000 0.0000 0.0000",
                "Ks 0.1000 0.1000 0.1000", "Ns 10", "d 1", "illum 2", ""]
        lines += [f"o fragment_{f}", f"usemtl fragment_{f}"]
        lines += [f"v {p[0]:.7g} {p[1]:.7g} {p[2]:.7g}" for p in v]
        lines += [f"f {a + 1 + n} {b + 1 + n} {c + 1 + n}" for a, b, c in faces]
        n += len(v)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    mtl_path.write_text("\n".join(mtl) + "\n", encoding="utf-8")
