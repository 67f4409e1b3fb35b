"""USD (Pixar's usd-core) for Blender, Houdini and usdview: one stage, metres, z up, one time code
per trajectory frame (``timeCodesPerSecond`` = the run's fps, time code = frame number).

Prims under ``/World``:

* ``Atoms/atom_<id>``: each atom as a Mesh, the surface of its rest shape (the convex hull the
  renderer's "solid" style draws), its points time-sampled (every mass of the atom, in trajectory
  order); ``primvars:displayColor`` (constant, time-sampled) is its fragment's colour (the
  palette entry of the fragment's lowest atom id, as the renderer's fragment colouring) and
  ``primvars:fragment`` its fragment id. Atoms without a surface (lineic or too few masses) go to
  ``Atoms/masses``, a Points prim. With ``points=True`` every mass is in ``Atoms/masses`` instead
  (widths: twice the contact radius; vertex colours by fragment).
* ``Cement/broken_at_<frame>`` and ``Cement/intact``: the cement links intact at the first
  exported frame as linear BasisCurves (two points a link, time-sampled), grouped by the frame at
  which they break; each group turns ``invisible`` at its frame.
* ``Ground``: a square Mesh at the ground height, around everything the exported frames cover.
* ``Pendulum/bob`` (a Sphere of the bob's radius, translated every frame) and
  ``Pendulum/rod`` (a curve from the pivot to the bob).
"""

from __future__ import annotations

import numpy as np

from ..links import CEMENT
from .errors import require


def _break_frame(traj, frames: np.ndarray) -> np.ndarray:
    """(L,) the first exported frame at which each link is broken (-1: intact at every one)."""
    out = np.full(len(traj.break_step), -1, np.int64)
    bs = traj.break_step
    for k in frames[::-1]:
        out[(bs >= 0) & (bs <= traj.step[k])] = k
    return out


def write_usd(traj, frames, path, points: bool = False) -> None:
    """Write the frames ``frames`` of ``traj`` as a USD stage at ``path`` (.usd/.usdc binary,
    .usda text). points: masses as Points with widths instead of one Mesh per atom."""
    require("usd")
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    from ..render.geometry import atom_surface

    frames = np.asarray(frames, dtype=np.int64)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(traj.fps)
    stage.SetFramesPerSecond(traj.fps)
    stage.SetStartTimeCode(float(frames[0]))
    stage.SetEndTimeCode(float(frames[-1]))
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    world.GetPrim().SetCustomDataByKey("tcement:run", traj.name)
    UsdGeom.Xform.Define(stage, "/World/Atoms")

    env = traj.environment
    piv, bob = int(env.get("pendulum_pivot", -1)), int(env.get("pendulum_bob", -1))
    pend = {m for m in (piv, bob) if m >= 0}
    pend_atoms = {int(traj.atom[m]) for m in pend}
    ids = traj.atom_ids
    r = traj.contact_radius
    rest_len = traj.link_rest[traj.link_type != CEMENT]
    ref = float(np.median(rest_len)) if len(rest_len) else 0.01
    width = np.where(r > 0, 2.0 * r, 0.3 * ref)

    meshes = []  # (UsdGeom.Mesh, mass indices, atom column)
    loose = []  # masses drawn as points
    for c, a in enumerate(ids):
        if int(a) in pend_atoms:
            continue
        ms = np.nonzero((traj.atom == a) & ~traj.hidden)[0]
        if not len(ms):
            continue
        got = None if points else atom_surface(traj.rest_position[ms], traj.atom_names[c])
        if got is None:
            loose.append(ms)
            continue
        tris, _closed = got
        m = UsdGeom.Mesh.Define(stage, f"/World/Atoms/atom_{int(a)}")
        m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        m.CreateDoubleSidedAttr(True)
        m.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(tris)))
        m.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in tris.reshape(-1)]))
        m.GetPrim().SetCustomDataByKey("tcement:atom", int(a))
        m.GetPrim().SetCustomDataByKey("tcement:atom_name", traj.atom_names[c])
        meshes.append((m, ms, c, m.CreatePointsAttr(), m.CreateExtentAttr(),
                       m.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant),
                       UsdGeom.PrimvarsAPI(m).CreatePrimvar("fragment", Sdf.ValueTypeNames.Int,
                                                            UsdGeom.Tokens.constant)))
    loose_ms = np.concatenate(loose) if loose else np.zeros(0, np.int64)
    pts_prim = None
    if len(loose_ms):
        pts_prim = UsdGeom.Points.Define(stage, "/World/Atoms/masses")
        pts_prim.CreateWidthsAttr(Vt.FloatArray([float(w) for w in width[loose_ms]]))
        pts_prim.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
        p_attr = pts_prim.CreatePointsAttr()
        p_ext = pts_prim.CreateExtentAttr()
        p_col = pts_prim.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex)
        p_frag = UsdGeom.PrimvarsAPI(pts_prim).CreatePrimvar("fragment", Sdf.ValueTypeNames.IntArray,
                                                             UsdGeom.Tokens.vertex)
        UsdGeom.PrimvarsAPI(pts_prim).CreatePrimvar("mass_id", Sdf.ValueTypeNames.IntArray,
                                                    UsdGeom.Tokens.vertex).Set(
            Vt.IntArray([int(i) for i in loose_ms]))

    # cement links intact at the first frame, grouped by the frame at which they break
    UsdGeom.Scope.Define(stage, "/World/Cement")
    cem = (traj.link_type == CEMENT) & traj.intact_at(traj.step[frames[0]])
    cem &= ~(traj.hidden[traj.pairs[:, 0]] | traj.hidden[traj.pairs[:, 1]]) if len(traj.pairs) else cem
    bf = _break_frame(traj, frames)
    groups = []
    for g in np.unique(bf[cem]):
        links = np.nonzero(cem & (bf == g))[0]
        name = "intact" if g < 0 else f"broken_at_{int(g):05d}"
        cv = UsdGeom.BasisCurves.Define(stage, f"/World/Cement/{name}")
        cv.CreateTypeAttr(UsdGeom.Tokens.linear)
        cv.CreateCurveVertexCountsAttr(Vt.IntArray([2] * len(links)))
        cv.CreateWidthsAttr(Vt.FloatArray([float(0.15 * ref)]))
        cv.SetWidthsInterpolation(UsdGeom.Tokens.constant)
        cv.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(0.1, 0.85, 0.25)]))
        vis = cv.CreateVisibilityAttr()
        vis.Set(UsdGeom.Tokens.inherited, Usd.TimeCode(float(frames[0])))
        if g >= 0:
            vis.Set(UsdGeom.Tokens.invisible, Usd.TimeCode(float(g)))
        groups.append((cv.CreatePointsAttr(), traj.pairs[links].reshape(-1), g))

    # ground and pendulum
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    bob_sphere = rod = None
    if bob >= 0:
        UsdGeom.Xform.Define(stage, "/World/Pendulum")
        bob_sphere = UsdGeom.Sphere.Define(stage, "/World/Pendulum/bob")
        bob_sphere.CreateRadiusAttr(float(env.get("bob_radius", 0.0)) or float(width[bob] / 2))
        bob_sphere.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(0.3, 0.3, 0.33)]))
        bob_op = bob_sphere.AddTranslateOp()
        if piv >= 0:
            rod = UsdGeom.BasisCurves.Define(stage, "/World/Pendulum/rod")
            rod.CreateTypeAttr(UsdGeom.Tokens.linear)
            rod.CreateCurveVertexCountsAttr(Vt.IntArray([2]))
            rod.CreateWidthsAttr(Vt.FloatArray([float(0.2 * ref)]))
            rod_pts = rod.CreatePointsAttr()

    def vec3(a):
        return Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(a, dtype=np.float32))

    for k in frames:
        fr = traj.frame(int(k))
        t = Usd.TimeCode(float(k))
        x = fr["positions"]
        vis = x[~traj.hidden]
        lo = np.minimum(lo, vis.min(axis=0))
        hi = np.maximum(hi, vis.max(axis=0))
        frag = fr["fragment"]
        colors = traj.fragment_colors(frag)
        for m, ms, c, p_at, e_at, col_pv, frag_pv in meshes:
            xm = x[ms]
            p_at.Set(vec3(xm), t)
            e_at.Set(vec3(np.stack([xm.min(axis=0), xm.max(axis=0)])), t)
            col_pv.Set(vec3(colors[c:c + 1]), t)
            frag_pv.Set(int(frag[c]), t)
        if pts_prim is not None:
            xm = x[loose_ms]
            cols = np.searchsorted(ids, traj.atom[loose_ms])
            p_attr.Set(vec3(xm), t)
            w = width[loose_ms][:, None] / 2
            p_ext.Set(vec3(np.stack([(xm - w).min(axis=0), (xm + w).max(axis=0)])), t)
            p_col.Set(vec3(colors[cols]), t)
            p_frag.Set(Vt.IntArray([int(v) for v in frag[cols]]), t)
        for p_at, idx, g in groups:
            if g < 0 or k < g:
                p_at.Set(vec3(x[idx]), t)
        if bob_sphere is not None:
            bob_op.Set(Gf.Vec3d(*map(float, x[bob])), t)
            if rod is not None:
                rod_pts.Set(vec3(x[[piv, bob]]), t)

    if "ground_height" in env:
        h = float(env["ground_height"])
        c = 0.5 * (lo + hi)
        half = 0.75 * float(max(hi[0] - lo[0], hi[1] - lo[1], 0.1))
        g = UsdGeom.Mesh.Define(stage, "/World/Ground")
        quad = [(c[0] - half, c[1] - half, h), (c[0] + half, c[1] - half, h), (c[0] + half, c[1] + half, h),
                (c[0] - half, c[1] + half, h)]
        g.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*q) for q in quad]))
        g.CreateFaceVertexCountsAttr(Vt.IntArray([4]))
        g.CreateFaceVertexIndicesAttr(Vt.IntArray([0, 1, 2, 3]))
        g.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        g.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*quad[0]), Gf.Vec3f(*quad[2])]))
        g.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(0.8, 0.79, 0.76)]))
    stage.GetRootLayer().Save()
