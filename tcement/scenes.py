"""Scene generators: from a validated :class:`tcement.config.Config` to a :class:`tcement.SceneBuilder`
(numpy only), and :func:`build_scene`, the paper's construction stage on the engine (settle under
gravity, then the instantaneous cement set).

Generators (metres, the atoms' local frames of :mod:`tcement.atoms`):

* blocks: atoms placed one by one.
* columns: ``count`` nested copies of one atom stacked by :func:`tcement.atoms.stacking.stack_offset`;
  with ``ceiling: true`` a fixed, hidden copy nests on top (the paper's invisible ceiling block).
* walls: lego bricks in a running bond (:func:`~tcement.atoms.stacking.running_bond_offsets`), or
  hexagonal blocks (hex_triple, hex_autopiled) laid end to end along y on one hcp lattice: in a row
  block j sits at ``(0.5 (j mod 2), j P, 0)`` mesh lengths (P = 3.5 sqrt 3 for hex_triple,
  1.5 sqrt 3 for hex_autopiled), so neighbouring end hexagons touch at one mesh length; row r sits
  ``r`` stacking offsets up (its bottom hexagons on the keys below) and odd rows are shifted by
  ``shift`` hexagons along the row (sqrt 3 mesh lengths each; default 2 for hex_triple,
  1 for hex_autopiled: a running bond). Every mass of the wall is then a site of one
  hcp lattice, so no two masses are closer than one mesh length.
* piles: atoms dropped at random (``simulation.seed``) over a square.
* meshes: a triangle mesh (a file, relative to the config file, or a shape made by code) filled
  with atoms on the atom's stacking lattice (:mod:`tcement.mesh`); group ``mesh<k>``.

Every atom gets named groups (``column0``, ``column0.atom3``, ``column0.top``, ``wall0.row0``,
``block2``, ``pile0``, ``mesh0``, ``ceiling``, ``all``) used by cement regions and foundations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .config import config_error

__all__ = ["SceneInfo", "make_atom", "populate", "cement_arguments", "build_scene", "stability_bound",
           "hex_wall_offsets", "default_contact_radius"]

SQ3 = math.sqrt(3.0)


@dataclass
class SceneInfo:
    """What the generators made, for analysis: atom groups (atom ids), the ceiling atoms, the
    pendulum (pivot and bob mass ids, the bob's release position), foundation masses, the contact
    radius (m), the ground height (m) and the release time (s, end of the construction stage)."""

    groups: dict = field(default_factory=dict)
    ceiling_atoms: list = field(default_factory=list)
    pivot: int | None = None
    bob: int | None = None
    bob_release: np.ndarray | None = None
    bob_radius: float = 0.0
    foundation_masses: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    foundation_atoms: list = field(default_factory=list)
    contact_radius: float = 0.0
    ground_height: float | None = None
    release_time: float = 0.0
    mesh: float = 0.01
    cement_links: int = 0
    stability_dt: float = float("inf")
    atom_keys: dict = field(default_factory=dict)  # atom id -> the config key that made it (scene.walls[0])
    atom_kinds: dict = field(default_factory=dict)  # atom id -> its tcement.atoms.Atom (local frame)

    def group(self, name: str) -> list:
        if name not in self.groups:
            raise KeyError(name)
        return self.groups[name]


# --------------------------------------------------------------------------- atoms
def make_atom(spec):
    """A :class:`tcement.atoms.Atom` from an :class:`~tcement.config.AtomSpec`."""
    from . import atoms as A

    kw = dict(mesh=spec.mesh, mass=spec.mass, stiffness=spec.stiffness, damping=spec.damping,
              prestress=spec.prestress)
    if spec.type == "helix":
        if spec.n_masses is not None:
            kw["n_masses"] = spec.n_masses
    return A.catalog()[spec.type](**kw)


def _yaw(deg: float) -> np.ndarray:
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rotvec_matrix(deg_vec) -> np.ndarray:
    from .transforms import rotation_matrix

    return rotation_matrix(np.radians(np.asarray(deg_vec, dtype=np.float64)))


def hex_wall_offsets(atom, per_row: int, rows: int, shift: int | None = None) -> np.ndarray:
    """(rows * per_row, 3) local translations (m) of a wall of hexagonal blocks (see module doc)."""
    from .atoms import stacking

    if atom.name == "hex_triple":
        period = 3.5 * SQ3
    elif atom.name == "hex_autopiled":
        period = 1.5 * SQ3
    else:
        raise ValueError(f"hexagonal walls are built of hex_triple or hex_autopiled, not {atom.name!r}")
    s = (2 if atom.name == "hex_triple" else 1) if shift is None else int(shift)
    up = stacking.stack_offset(atom)[2]
    out = []
    for r in range(rows):
        ry = (r % 2) * s * SQ3  # (0, sqrt 3) is a lattice vector: the hcp lattice is kept
        for j in range(per_row):
            out.append((0.5 * (j % 2) * atom.mesh, (j * period + ry) * atom.mesh, r * up))
    return np.array(out, dtype=np.float64)


def default_contact_radius(cfg) -> float:
    """Half the smallest atom mesh of the scene (m)."""
    meshes = [s.atom.mesh for s in (list(cfg.scene.blocks) + list(cfg.scene.columns) + list(cfg.scene.walls)
                                    + list(cfg.scene.piles) + list(cfg.scene.meshes))]
    return 0.5 * min(meshes)


def _add(b, info, atom, position, rotation=None, velocity=(0.0, 0.0, 0.0), fixed=False, groups=(), key=None):
    aid = b.add_atom(atom, position=position, rotation=rotation, velocity=velocity, fixed=fixed)
    for g in ("all",) + tuple(groups):
        info.groups.setdefault(g, []).append(aid)
    info.atom_keys[aid] = key
    info.atom_kinds[aid] = atom
    return aid


def _make(cfg, item, key):
    """make_atom(item.atom), the catalog's own checks reported as a ConfigError on ``key``.atom."""
    try:
        return make_atom(item.atom)
    except ValueError as e:
        raise config_error(cfg, f"{key}.atom", f"cannot make a {item.atom.type} atom: {e}") from None


def _check_coincident(cfg, b, info):
    """Refuse two masses at the same place: two atoms placed on top of each other (a duplicated
    block or column), or an atom whose mesh is lost in the rounding of its position. Either
    would give links and cement of zero rest length."""
    from .neighbours import pairs_within

    x = b.positions()
    pairs = pairs_within(x, 1e-6 * info.mesh)
    if not len(pairs):
        return
    ids = b.atom_ids()
    i, j = (int(v) for v in pairs[0])
    a, c = sorted((int(ids[i]), int(ids[j])))
    where = [round(float(v), 6) for v in x[i]]
    ka, kc = info.atom_keys.get(a) or "scene", info.atom_keys.get(c) or "scene"
    if a == c:
        raise config_error(cfg, f"{ka}.atom.mesh", f"masses {i} and {j} of atom {a} coincide at {where} m: its mesh "
                           f"{info.atom_kinds[a].mesh:g} m is lost in the rounding of its position")
    what = f"its atom {c} sits on atom {a} of {ka}" if kc != ka else f"its atoms {a} and {c} sit on each other"
    raise config_error(cfg, kc, f"{what} (masses {i} and {j} coincide at {where} m); atoms may touch but not "
                                "overlap: move or remove one")


def populate(cfg):
    """Place every atom and the environment of ``cfg`` into a new SceneBuilder (numpy only, no
    cement). Returns (builder, SceneInfo)."""
    import tcement as tc
    from .atoms import stacking

    env = cfg.environment
    b = tc.SceneBuilder(gravity=env.gravity, medium_damping=env.medium_damping)
    info = SceneInfo()
    meshes = []
    # ---------------------------------------------------------------- blocks
    for k, s in enumerate(cfg.scene.blocks):
        atom = _make(cfg, s, f"scene.blocks[{k}]")
        meshes.append(atom.mesh)
        groups = [f"block{k}"] + ([s.group] if s.group else [])
        aid = _add(b, info, atom, np.asarray(s.position), rotation=_rotvec_matrix(s.rotation),
                   velocity=s.velocity, fixed=s.fixed, groups=groups, key=f"scene.blocks[{k}]")
        if s.fixed and s.group == "ceiling":  # a hand-placed ceiling block: a hidden support
            info.ceiling_atoms.append(aid)
            info.groups["all"].remove(aid)
            b.hidden_masses.append(b.atom_masses(aid))
    # ---------------------------------------------------------------- columns
    for k, s in enumerate(cfg.scene.columns):
        atom = _make(cfg, s, f"scene.columns[{k}]")
        meshes.append(atom.mesh)
        R = _yaw(s.yaw)
        try:
            offs = stacking.column_offsets(atom, s.count + (1 if s.ceiling else 0))
        except ValueError as e:
            raise config_error(cfg, f"scene.columns[{k}].atom.type", str(e)) from None
        base = np.asarray(s.position, dtype=np.float64)
        for i in range(s.count):
            g = [f"column{k}", f"column{k}.atom{i}"]
            if i == s.count - 1:
                g.append(f"column{k}.top")
            if i == 0:
                g.append(f"column{k}.bottom")
            _add(b, info, atom, base + R @ offs[i], rotation=R, groups=g, key=f"scene.columns[{k}]")
        if s.ceiling:
            cid = _add(b, info, atom, base + R @ offs[s.count], rotation=R, fixed=True,
                       groups=["ceiling", f"column{k}.ceiling"], key=f"scene.columns[{k}].ceiling")
            info.groups["all"].remove(cid)
            info.ceiling_atoms.append(cid)
            b.hidden_masses.append(b.atom_masses(cid))
    # ---------------------------------------------------------------- walls
    for k, s in enumerate(cfg.scene.walls):
        atom = _make(cfg, s, f"scene.walls[{k}]")
        meshes.append(atom.mesh)
        R = _yaw(s.yaw)
        if atom.name == "lego":
            offs = stacking.running_bond_offsets(atom, s.per_row, s.rows, shift=s.shift)
        elif atom.name in ("hex_triple", "hex_autopiled"):
            offs = hex_wall_offsets(atom, s.per_row, s.rows, s.shift)
        else:
            raise config_error(cfg, f"scene.walls[{k}].atom.type", "walls are built of lego, hex_triple or "
                               f"hex_autopiled, not {atom.name!r}")
        base = np.asarray(s.position, dtype=np.float64)
        for idx, off in enumerate(offs):
            r, c = divmod(idx, s.per_row)
            _add(b, info, atom, base + R @ off, rotation=R,
                 groups=[f"wall{k}", f"wall{k}.row{r}", f"wall{k}.row{r}.atom{c}"], key=f"scene.walls[{k}]")
    # ---------------------------------------------------------------- piles
    from .transforms import rotation_matrix

    rng = np.random.default_rng(cfg.simulation.seed)
    for k, s in enumerate(cfg.scene.piles):
        atom = _make(cfg, s, f"scene.piles[{k}]")
        meshes.append(atom.mesh)
        c = np.asarray(s.center, dtype=np.float64)
        h = float(np.ptp(atom.positions[:, 2]))
        for i in range(s.count):
            xy = (rng.random(2) - 0.5) * s.spread
            ang = rng.normal(size=3)
            ang *= rng.random() * math.pi / max(np.linalg.norm(ang), 1e-12)
            R = rotation_matrix(ang)
            centre = atom.positions.mean(axis=0)
            pos = np.array([c[0] + xy[0], c[1] + xy[1], c[2] + i * (s.spacing + h)]) - R @ centre
            _add(b, info, atom, pos, rotation=R, groups=[f"pile{k}", f"pile{k}.atom{i}"], key=f"scene.piles[{k}]")
    # ---------------------------------------------------------------- meshes
    for k, s in enumerate(cfg.scene.meshes):
        atom = _make(cfg, s, f"scene.meshes[{k}]")
        meshes.append(atom.mesh)
        _add_mesh(cfg, b, info, s, atom, k)
    info.mesh = min(meshes)
    _check_coincident(cfg, b, info)

    # ---------------------------------------------------------------- environment
    col = env.collisions
    r = col.radius if col.radius is not None else 0.5 * info.mesh
    info.contact_radius = r
    if col.enabled:
        b.enable_collisions(tc.ViscoElasticBuffer(stiffness=col.stiffness, threshold=2.0 * r, damping=col.damping),
                            radius=r, skin=col.skin)
    g = env.ground
    if g.enabled:
        fr = None
        if env.friction is not None:
            fr = tc.DryFriction(static=float(env.friction.static), kinetic=float(env.friction.kinetic))
        b.add_ground(height=g.height, stiffness=g.stiffness, damping=g.damping, friction=fr, radius=g.radius)
        info.ground_height = g.height
    elif env.friction is not None:
        raise config_error(cfg, "environment.friction", "dry friction needs a ground (environment.ground.enabled: true)")
    fnd = env.foundations
    if fnd is not None and fnd.groups:
        ids = []
        for gname in fnd.groups:
            if gname not in info.groups:
                raise config_error(cfg, "environment.foundations.groups", f"unknown group {gname!r}; the scene has "
                                   + ", ".join(sorted(info.groups, key=_natural)))
            for aid in info.groups[gname]:
                m = b.atom_masses(aid)
                if fnd.anchor != "all":
                    m = m[_anchor_masses(cfg, info, aid, fnd.anchor)]
                ids.append(m)
                info.foundation_atoms.append(aid)
        ids = np.unique(np.concatenate(ids)) if ids else np.zeros(0, np.int64)
        b.fasten(ids, stiffness=fnd.stiffness, damping=fnd.damping)
        info.foundation_masses = ids
    sh = env.shaker
    if sh is not None:
        if not g.enabled and not (fnd is not None and fnd.groups):
            raise config_error(cfg, "environment.shaker", "a shaking table moves the ground and the foundations: "
                               "this scene has neither (environment.ground.enabled is false, no foundations)")
        # the shaker's clock starts at the release, after the settle stage's steps
        t0 = int(round(cfg.simulation.settle_time / cfg.simulation.dt)) * cfg.simulation.dt
        shakes = [tc.Sinusoid(amplitude=tuple(k.amplitude), frequency=k.frequency, phase=k.phase,
                              start=t0 + k.start, ramp=k.ramp, duration=k.duration)
                  for k in (sh if isinstance(sh, list) else [sh])]
        if not shakes:
            raise config_error(cfg, "environment.shaker", "an empty list of shakes: give one or more, or null")
        b.shake(shakes[0] if len(shakes) == 1 else tc.MotionSum(tuple(shakes)))
    p = env.pendulum
    if p is not None and p.enabled:
        d = p.direction
        plane = {"x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0),
                 "-y": (0.0, -1.0, 0.0)}.get(d, d) if isinstance(d, str) else tuple(d)
        if math.hypot(plane[0], plane[1]) == 0:
            raise config_error(cfg, "environment.pendulum.direction", "the swing direction must have a horizontal component")
        bob = b.add_pendulum(pivot=p.pivot, bob_mass=p.bob_mass, length=p.length, angle=math.radians(p.angle),
                             plane=plane, rod_stiffness=p.rod_stiffness, bob_radius=p.bob_radius)
        info.bob = int(bob)
        info.pivot = int(b.pendulum[0])
        info.bob_release = b.positions()[bob].copy()
        info.bob_radius = p.bob_radius if p.bob_radius is not None else r
    return b, info


def mesh_source(cfg, spec):
    """The mesh file path of a ``scene.meshes`` item (relative paths are taken from the config
    file's folder; the working directory for a config made in code) or the shape made by code."""
    from pathlib import Path

    from . import mesh as M

    if spec.file is not None:
        p = Path(spec.file).expanduser()
        src = getattr(cfg, "_source", None)
        if not p.is_absolute() and src and not str(src).startswith("<"):
            p = Path(src).resolve().parent / p
        return p
    params = spec.shape.model_dump()
    return M.shape(params.pop("type"), **params)


_VOXELS: dict = {}


def _voxels(src, spec, atom, label):
    """tcement.mesh.voxelize, remembered for the last few meshes (a scene is populated twice: for
    the stability bound and for the run). A file is known by its path, size and mtime."""
    from pathlib import Path

    from . import mesh as M
    from .config import MAX_ATOMS

    if isinstance(src, Path):
        try:
            st = src.stat()
            what = (str(src.resolve()), st.st_size, st.st_mtime_ns)
        except OSError:
            what = None
    else:
        what = spec.shape.model_dump_json()
    key = None if what is None else (what, spec.atom.model_dump_json(), repr(spec.scale), spec.fill,
                                     spec.thickness, label)
    if key is not None and key in _VOXELS:
        return _VOXELS[key]
    vox = M.voxelize(src, atom, scale=spec.scale, fill=spec.fill, thickness=spec.thickness, label=label,
                     max_atoms=MAX_ATOMS)
    if key is not None:
        if len(_VOXELS) >= 8:
            _VOXELS.pop(next(iter(_VOXELS)))
        _VOXELS[key] = vox
    return vox


def _add_mesh(cfg, b, info, spec, atom, k):
    """Voxelize and place ``scene.meshes[k]``; MeshError and the scene caps as ConfigErrors."""
    from . import mesh as M
    from .config import MAX_ATOMS, MAX_MASSES

    key = f"scene.meshes[{k}]"
    label = f"mesh file {spec.file}" if spec.file is not None else f"shape {spec.shape.type}"
    try:
        src = mesh_source(cfg, spec)
        if spec.file is not None:
            label = f"mesh file {src}"
        vox = _voxels(src, spec, atom, label)
    except M.MeshError as e:
        field = e.field or ("file" if spec.file is not None else "shape")
        raise config_error(cfg, key if field == "atoms" else f"{key}.{field}", str(e)) from None
    n_atoms = len(np.unique(b.atom_ids())) + vox.count
    n_masses = b.mass_count + vox.count * atom.n_masses
    if vox.count > MAX_ATOMS or n_atoms > MAX_ATOMS or n_masses > MAX_MASSES:
        what = (f"{n_masses} masses, more than the {MAX_MASSES}" if n_masses > MAX_MASSES
                else f"{n_atoms} atoms, more than the {MAX_ATOMS}")
        raise config_error(cfg, key, f"{label} fills {vox.count} {atom.name} atoms of {atom.n_masses} masses: "
                                     f"the scene would have {what} a scene may have; use a smaller scale or a "
                                     "larger atom mesh")
    aids = M.place(b, vox, atom, position=spec.position, rotation=_rotvec_matrix(spec.rotation),
                   density=spec.density, fixed=spec.fixed)
    for aid in aids.tolist():
        for g in ("all", f"mesh{k}"):
            info.groups.setdefault(g, []).append(aid)
        info.atom_keys[aid] = key
        info.atom_kinds[aid] = atom
    return aids


def _anchor_masses(cfg, info, aid, anchor):
    """Indices (within the atom) of the masses of anchor group ``anchor`` of atom ``aid`` (from the
    atom it was made of: two helices of the same group may have different lengths)."""
    atom = info.atom_kinds[int(aid)]
    name = atom.name
    if anchor not in atom.anchors:
        raise config_error(cfg, "environment.foundations.anchor", f"atom {name!r} has no anchor group {anchor!r}; "
                           f"it has {', '.join(sorted(atom.anchors))} (or use 'all')")
    return atom.anchors[anchor]


def cement_arguments(cfg, info, builder):
    """(tc.Cement, contact_distance m, regions) for ``builder.cement`` / ``sim.cement``."""
    import tcement as tc

    c = cfg.cement
    def fatigue(spec):
        return None if spec is None else tc.Fatigue(exponent=spec.exponent, endurance=spec.endurance,
                                                    hysteresis=spec.hysteresis)

    law = dict(stiffness=c.stiffness, damping=c.damping, compression_stiffness=c.compression_stiffness,
               repulsion_stiffness=c.repulsion_stiffness, peak_ratio=c.peak_ratio, break_ratio=c.break_ratio,
               free_ratio=c.free_ratio, fatigue=fatigue(c.fatigue))

    def merged(over, where):
        d = dict(law)
        for k, v in over.model_dump().items():
            if k in d and v is not None and k != "fatigue":
                d[k] = v
        if over.fatigue is not None:
            d["fatigue"] = fatigue(over.fatigue)
        if not d["peak_ratio"] < d["break_ratio"] < d["free_ratio"]:
            raise config_error(cfg, where, "need 1 < peak_ratio < break_ratio < free_ratio after the override, got "
                               f"{d['peak_ratio']}, {d['break_ratio']}, {d['free_ratio']}")
        return tc.Cement(**d)

    base = tc.Cement(**law)
    cd = c.contact_distance if c.contact_distance is not None else 1.05 * info.mesh
    regions = []
    if c.ceiling is not None and info.ceiling_atoms:
        regions.append((tc.Region(atoms=tuple(info.ceiling_atoms), any_atom=True), merged(c.ceiling, "cement.ceiling")))
    for k, rg in enumerate(c.regions):
        atoms = set()
        sel = False
        if rg.groups is not None:
            sel = True
            for gname in rg.groups:
                if gname not in info.groups:
                    raise config_error(cfg, f"cement.regions[{k}].groups", f"unknown group {gname!r}; the scene has "
                                       + ", ".join(sorted(info.groups, key=_natural)))
                atoms |= set(info.groups[gname])
        if rg.atoms is not None:
            sel = True
            known = set(info.groups.get("all", [])) | set(info.ceiling_atoms)
            bad = sorted(set(rg.atoms) - known)
            if bad:
                raise config_error(cfg, f"cement.regions[{k}].atoms", f"unknown atom ids {bad} (the scene has "
                                   f"atoms 0..{max(known) if known else -1})")
            atoms |= set(rg.atoms)
        box = None if rg.box is None else tuple(tuple(v) for v in rg.box)
        region = tc.Region(box=box, atoms=tuple(sorted(atoms)) if sel else None, any_atom=rg.any_atom)
        regions.append((region, merged(rg, f"cement.regions[{k}]")))
    return base, cd, regions


def _natural(s):
    import re

    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s)]


def stability_bound(cfg) -> float:
    """The engine's stability bound on dt (s) for ``cfg``, with the cement set at the initial
    positions (numpy only: no kernel is compiled)."""
    b, info = populate(cfg)
    if cfg.cement.enabled:
        params, cd, regions = cement_arguments(cfg, info, b)
        b.cement(params, contact_distance=cd, regions=regions)
    extra = cfg.simulation.settle_damping if cfg.simulation.settle_time > 0 else 0.0
    b.medium_damping += extra
    return b.max_stable_dt()


def build_scene(cfg, arch: str | None = None, threads: int | None = None, timings=None):
    """The paper's construction stage for ``cfg``: place the atoms, let them settle under gravity
    for ``simulation.settle_time`` (with ``settle_damping`` added to the medium), set the cement
    between two steps at the settled positions, and put the pendulum's bob back at its release
    point at rest (``hold``). Returns the :class:`tcement.Simulation`; ``sim.scene`` is the
    :class:`SceneInfo`. ``timings``: a :class:`tcement.timings.Timings` that gets the phases
    ``scene`` (numpy), ``compile`` (finalize and the rebuild after settling) and ``settle``."""
    from .timings import Timings

    T = timings if timings is not None else Timings()
    s = cfg.simulation
    arch = arch or s.arch
    threads = threads if threads is not None else s.threads
    settle = s.settle_time > 0
    check = s.check_stability
    with T.phase("scene"):
        b, info = populate(cfg)
        medium = b.medium_damping
        cement_args = cement_arguments(cfg, info, b) if cfg.cement.enabled else None
        # the bound with the cement set at the initial positions and the settle viscosity: on a
        # copy when the scene settles first (its cement is set later, where the atoms came to rest)
        probe = b.copy() if settle else b
        new = np.zeros(0)
        if cement_args is not None:
            new = probe.cement(cement_args[0], contact_distance=cement_args[1], regions=cement_args[2])
        probe.medium_damping = medium + (s.settle_damping if settle else 0.0)
        bound = probe.max_stable_dt()
        probe.medium_damping = medium
        info.stability_dt = bound
        if settle and cement_args is not None:
            # room for the cement set after settling (about as many pairs as at the start: a few
            # less on the paper's walls), so that setting it compiles nothing again
            b.reserve_links(len(new) + max(16, len(new) // 8), [cement_args[0], *(p for _, p in cement_args[2])])
    if check and s.dt > bound:
        raise config_error(cfg, "simulation.dt", f"{s.dt:g} s is over the stability bound {bound:.4g} s of this "
                                                 f"scene (stiffest mass: links, cement, ground and contacts); "
                                                 f"use dt <= {bound:.4g}")
    final = dict(dt=s.dt, precision=s.precision, arch=arch, threads=threads, steps_per_launch=s.steps_per_launch,
                 execution=s.execution, check_stability=check, anchors=s.anchors)
    if settle:
        b.medium_damping = medium + s.settle_damping
        with T.phase("compile"):
            sim = b.finalize(**final)
        with T.phase("settle"):
            sim.step(int(round(s.settle_time / s.dt)))
        # the medium goes back to normal: sim.cement rebuilds the model from the builder
        b.medium_damping = medium
        with T.phase("compile"):
            if cement_args is not None:
                new = sim.cement(cement_args[0], contact_distance=cement_args[1], regions=cement_args[2],
                                 check_stability=check)
            else:
                _rebuild_without_cement(sim, check)
    else:
        with T.phase("compile"):
            sim = b.finalize(**final)
    info.cement_links = int(len(new))
    info.release_time = sim.time
    p = cfg.environment.pendulum
    if settle and info.bob is not None and p.hold:
        x = sim.positions()
        xp = sim.previous_positions()
        x[info.bob] = info.bob_release
        xp[info.bob] = info.bob_release
        sim.set_positions(x, previous=xp)
    sim.scene = info
    return sim


def _rebuild_without_cement(sim, check_stability: bool = True):
    """After a settle stage without cement: rebuild the model so the medium viscosity is back to
    normal (``sim.cement`` with no pair does exactly that)."""
    import tcement as tc

    sim.cement(tc.Cement(stiffness=0.0), contact_distance=1e-12, check_stability=check_stability)
