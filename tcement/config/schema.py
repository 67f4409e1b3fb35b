"""The pydantic schema of a ``tcement`` YAML config (units in each field's description),
the size limits a config may ask for, and :func:`check_limits` / :func:`run_length`."""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal, Optional, Union

from pydantic import (BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, Tag, field_validator,
                      model_validator)

from ..launch import MAX_STEPS_PER_LAUNCH, STEPS_PER_LAUNCH

from .problems import _short, config_error

__all__ = ["Config", "AtomSpec", "CementSpec", "FatigueSpec", "ShakerSpec", "RegionSpec", "ColumnSpec", "WallSpec", "PileSpec",
           "BlockSpec", "MeshSpec", "VaseShape", "SphereShape", "BoxShape", "MESH_ATOM_TYPES", "SceneSpec",
           "EnvironmentSpec", "SimulationSpec", "OutputSpec", "COLOR_MODES",
           "MAX_MASSES", "MAX_ATOMS", "MAX_FRAMES", "MAX_STEPS", "MAX_SUBSTEPS", "MAX_HELIX_MASSES",
           "MAX_COORDINATE", "check_limits", "run_length"]

#: Largest scene and run a config may ask for: masses and atoms (counted from the scene section
#: before anything is built; placing atoms costs more than linear in their number), frames
#: (duration x fps), time steps (settle + run; the engine counts steps in 32 bits), steps fused in
#: one kernel (a static unroll: compile time grows with it), masses of a helix atom (its prestress
#: is a dense least-squares problem, cubic in the masses).
MAX_MASSES = 2_000_000
MAX_ATOMS = 10_000
MAX_FRAMES = 1_000_000
MAX_STEPS = 1_000_000_000
MAX_SUBSTEPS = MAX_STEPS_PER_LAUNCH  # (its old name)
MAX_HELIX_MASSES = 500


# --------------------------------------------------------------------------- field types
def _number(v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"expected a number, got {type(v).__name__} {_short(v)}")
    try:
        f = float(v)
    except OverflowError:  # an integer beyond the float range (pydantic only reports ValueError)
        raise ValueError(f"expected a finite number, got an integer of about {int(abs(v).bit_length() * 0.30103) + 1} "
                         "digits, beyond the range of a float") from None
    if not math.isfinite(f):
        raise ValueError(f"expected a finite number, got {v!r}")
    return f


def _integer(v):
    if isinstance(v, bool):
        raise ValueError(f"expected an integer, got {v!r}")
    if isinstance(v, float) and v.is_integer():
        return int(v)
    if not isinstance(v, int):
        raise ValueError(f"expected an integer, got {type(v).__name__} {v!r}")
    return v


def _boolean(v):
    if not isinstance(v, bool):
        raise ValueError(f"expected true or false, got {v!r}")
    return v


Num = Annotated[float, BeforeValidator(_number)]
Int = Annotated[int, BeforeValidator(_integer)]
Bool = Annotated[bool, BeforeValidator(_boolean)]
Vec3 = tuple[Num, Num, Num]

#: Bound on every coordinate of a position (m), velocity (m/s), gravity (m/s^2), rotation vector
#: (degrees) and direction: far inside the engine's blow-up limit (1e6 m) and the float range.
MAX_COORDINATE = 1e4


def _bounded3(limit: float):
    c = Annotated[float, BeforeValidator(_number), Field(ge=-limit, le=limit)]
    return tuple[c, c, c]


Pos3 = _bounded3(MAX_COORDINATE)


def _f(default, description: str, **kw):
    return Field(default, description=description, **kw)


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True, frozen=False)


# --------------------------------------------------------------------------- scene
ATOM_TYPES = ("cube", "parallelepiped", "lego", "hex_compact", "hex_autopiled", "hex_triple", "lath", "helix")


class AtomSpec(_Spec):
    """One kind of unbreakable atom (tcement.atoms.catalog())."""

    type: Literal[ATOM_TYPES] = _f("hex_triple", "atom kind from the catalog (tcement atoms lists them)")
    mesh: Num = _f(0.01, "mesh length: the unit link length of the atom, m (1e-6 to 10)", ge=1e-6, le=10.0)
    mass: Num = _f(0.005, "mass of each point of the atom, kg", gt=0, le=1e4)
    stiffness: Num = _f(5000.0, "stiffness of every link inside the atom, N/m", gt=0, le=1e9)
    damping: Num = _f(0.5, "viscosity of every link inside the atom, N*s/m", ge=0, le=1e6)
    prestress: Num = _f(0.01, "prestress: largest relative strain |L - L0| / L of a link, dimensionless",
                        ge=0, lt=0.2)
    n_masses: Optional[Int] = _f(None, "helix only: number of masses (default 100; its prestress costs n^3 to "
                                       "build, about 1 s at the largest)", ge=5, le=MAX_HELIX_MASSES)


class BlockSpec(_Spec):
    """One atom placed by hand."""

    atom: AtomSpec = _f(AtomSpec(), "the atom")
    position: Pos3 = _f((0.0, 0.0, 0.0), "where the atom's local origin goes, m (each within +-1e4)")
    rotation: Pos3 = _f((0.0, 0.0, 0.0), "rotation vector (axis * angle), degrees (each within +-1e4)")
    velocity: Pos3 = _f((0.0, 0.0, 0.0), "initial velocity of every mass, m/s (each within +-1e4)")
    fixed: Bool = _f(False, "true: every mass of the atom is held fixed (a support)")
    group: Optional[str] = _f(None, "name of a group to put the atom in (for regions, foundations); a fixed "
                                    "block in group 'ceiling' is a hidden support cemented like a ceiling")


class ColumnSpec(_Spec):
    """A vertical column of nested copies of one atom (stacking rule of tcement.atoms.stacking)."""

    atom: AtomSpec = _f(AtomSpec(), "the atom the column is built of")
    count: Int = _f(7, "number of atoms in the column", ge=1, le=1000)
    position: Pos3 = _f((0.0, 0.0, 0.0), "local origin of the lowest atom, m (each within +-1e4)")
    yaw: Num = _f(0.0, "rotation of the whole column about the vertical axis, degrees", ge=-360, le=360)
    ceiling: Bool = _f(False, "true: a fixed, hidden copy of the atom nests on top of the column and is "
                              "cemented to it (the paper's invisible ceiling block)")


class WallSpec(_Spec):
    """A wall of rows of atoms. lego: running bond along x (tcement.atoms.stacking); hex_triple /
    hex_autopiled: rows of blocks end to end along y on the hcp lattice, each row nested in the keys
    of the one below and shifted by ``shift`` hexagons (a running bond)."""

    atom: AtomSpec = _f(AtomSpec(), "the atom the wall is built of (lego, hex_triple or hex_autopiled)")
    rows: Int = _f(5, "number of rows", ge=1, le=1000)
    per_row: Int = _f(6, "atoms per row", ge=1, le=1000)
    position: Pos3 = _f((0.0, 0.0, 0.0), "local origin of the first atom of the lowest row, m (each within +-1e4)")
    yaw: Num = _f(0.0, "rotation of the whole wall about the vertical axis, degrees", ge=-360, le=360)
    shift: Optional[Int] = _f(None, "running-bond shift of every other row, in mesh lengths (lego, "
                                    "default 2) or in hexagons of sqrt 3 mesh lengths along the row (hex_triple default 2, "
                                    "hex_autopiled 1)",
                              ge=0, le=100)


class PileSpec(_Spec):
    """A random pile: atoms dropped from above a square area (settle before cementing)."""

    atom: AtomSpec = _f(AtomSpec(), "the atom")
    count: Int = _f(10, "number of atoms", ge=1, le=10_000)
    center: Pos3 = _f((0.0, 0.0, 0.1), "centre of the drop region's floor, m (each within +-1e4)")
    spread: Num = _f(0.1, "side of the square drop area, m", gt=0, le=1e3)
    spacing: Num = _f(0.05, "vertical distance between successive drops, m", gt=0, le=1e3)


# the atoms a mesh can be filled with (tcement.mesh.TILING_ATOMS; repeated here so that the schema
# does not import trimesh)
MESH_ATOM_TYPES = ("cube", "parallelepiped", "lego", "lath")
_Len = Annotated[float, BeforeValidator(_number), Field(gt=0, le=100.0)]


def _shape_name(v):
    return {"type": v} if isinstance(v, str) else v


class VaseShape(_Spec):
    """An open vase: a surface of revolution about z from its foot (z = 0) to its lip (tcement.mesh.vase)."""

    type: Literal["vase"] = _f("vase", "the shape")
    height: _Len = _f(0.22, "height from the foot to the lip, m")
    radius: _Len = _f(0.08, "radius of the belly (at 0.4 height), m")
    foot_radius: _Len = _f(0.05, "radius of the flat foot, m")
    neck_radius: _Len = _f(0.04, "radius of the neck (at 0.8 height), m")
    lip_radius: _Len = _f(0.055, "radius of the lip, m")
    sections: Int = _f(48, "facets around the axis", ge=8, le=1024)


class SphereShape(_Spec):
    """A closed icosphere centred on the origin (tcement.mesh.sphere)."""

    type: Literal["sphere"] = _f("sphere", "the shape")
    radius: _Len = _f(0.05, "radius, m")
    subdivisions: Int = _f(3, "icosphere subdivisions (20 x 4^n facets)", ge=0, le=6)


class BoxShape(_Spec):
    """A closed box centred on the origin (tcement.mesh.box)."""

    type: Literal["box"] = _f("box", "the shape")
    extents: tuple[_Len, _Len, _Len] = _f((0.1, 0.1, 0.1), "sides along x, y, z, m")


def _shape_tag(v):
    t = v.get("type") if isinstance(v, dict) else getattr(v, "type", None)
    return f"{t}-shape" if t in ("vase", "sphere", "box") else None


# tags with a '-' keep the shape's name out of error key paths (scene.meshes[0].shape.height)
ShapeSpec = Annotated[Union[Annotated[VaseShape, Tag("vase-shape")], Annotated[SphereShape, Tag("sphere-shape")],
                            Annotated[BoxShape, Tag("box-shape")]],
                      Discriminator(_shape_tag, custom_error_type="shape_type",
                                    custom_error_message="type must be vase, sphere or box"),
                      BeforeValidator(_shape_name)]
_Scale = Annotated[float, BeforeValidator(_number), Field(gt=0, le=1e4)]


class MeshSpec(_Spec):
    """A triangle mesh filled with atoms on the atom's stacking lattice (tcement.mesh)."""

    file: Optional[str] = _f(None, "mesh file (OBJ, STL, PLY, glTF/GLB, OFF), relative to the config file")
    shape: Optional[ShapeSpec] = _f(None, "a shape made by code instead of a file: vase, sphere or box, "
                                          "with its parameters ({type: vase, height: 0.2, ...})")
    scale: Union[_Scale, tuple[_Scale, _Scale, _Scale]] = _f(1.0, "mesh units to m: one factor or x, y, z factors")
    position: Pos3 = _f((0.0, 0.0, 0.0), "where the mesh's origin goes, m (each within +-1e4)")
    rotation: Pos3 = _f((0.0, 0.0, 0.0), "rotation vector (axis * angle) about the mesh's origin, degrees")
    atom: AtomSpec = _f(AtomSpec(type="cube"), "the atom the mesh is filled with (cube, parallelepiped, lego "
                                               "or lath: they tile space)")
    fill: Literal["solid", "shell"] = _f("solid", "solid: every cell whose centre is inside; shell: inside and "
                                                  "within thickness of the surface")
    thickness: Optional[_Len] = _f(None, "shell thickness, m (fill: shell only)")
    density: Optional[Num] = _f(None, "kg/m^3: each atom weighs density x its lattice cell volume (default: "
                                      "the atom's own mass)", gt=0, le=1e6)
    fixed: Bool = _f(False, "true: every mass held fixed (a support)")

    @field_validator("atom")
    @classmethod
    def _tiles(cls, v):
        if v.type not in MESH_ATOM_TYPES:
            raise ValueError(f"atom type {v.type!r} does not tile space on a box lattice; a mesh is filled with "
                             + ", ".join(MESH_ATOM_TYPES))
        return v

    @model_validator(mode="after")
    def _source_and_fill(self):
        if (self.file is None) == (self.shape is None):
            raise ValueError("give exactly one of file (a mesh file) or shape (vase, sphere, box)")
        if self.fill == "shell" and self.thickness is None:
            raise ValueError("fill: shell needs a thickness (m)")
        if self.fill == "solid" and self.thickness is not None:
            raise ValueError("thickness is for fill: shell only")
        return self


class SceneSpec(_Spec):
    blocks: list[BlockSpec] = _f([], "atoms placed one by one")
    columns: list[ColumnSpec] = _f([], "columns of nested atoms")
    walls: list[WallSpec] = _f([], "walls of atoms")
    piles: list[PileSpec] = _f([], "random piles of atoms")
    meshes: list[MeshSpec] = _f([], "triangle meshes (files or shapes made by code) filled with atoms")

    @model_validator(mode="after")
    def _not_empty(self):
        if not (self.blocks or self.columns or self.walls or self.piles or self.meshes):
            raise ValueError("the scene is empty: give at least one of blocks, columns, walls, piles, meshes")
        return self


# --------------------------------------------------------------------------- cement
class CementLaw(_Spec):
    """Parameters of the four-zone cement link (tcement.Cement); ratios are of the rest length d0."""

    stiffness: Num = _f(5000.0, "cohesion slope k (zone 2), N/m", ge=0, le=1e9)
    damping: Num = _f(0.2, "viscosity in zones 1-2, N*s/m", ge=0, le=1e6)
    compression_stiffness: Optional[Num] = _f(None, "zone-1 repulsion slope, N/m (default: stiffness)",
                                              ge=0, le=1e9)
    repulsion_stiffness: Optional[Num] = _f(None, "zone-3 repulsion slope, N/m (default 0.1 * stiffness)",
                                            ge=0, le=1e9)
    peak_ratio: Num = _f(1.01, "d_peak / d0: the attraction peaks here, dimensionless", gt=1.0, le=10.0)
    break_ratio: Num = _f(1.03, "d_break / d0: cohesion ends here, dimensionless", gt=1.0, le=10.0)
    free_ratio: Num = _f(1.06, "d_free / d0: beyond it the link is broken for ever, dimensionless",
                         gt=1.0, le=10.0)
    fatigue: Optional[FatigueSpec] = _f(None, "fatigue under repeated loads below the peak; null: none")

    @model_validator(mode="after")
    def _ratios(self):
        if not self.peak_ratio < self.break_ratio < self.free_ratio:
            raise ValueError(f"need 1 < peak_ratio < break_ratio < free_ratio, got {self.peak_ratio}, "
                             f"{self.break_ratio}, {self.free_ratio}")
        return self


class FatigueSpec(_Spec):
    """Fatigue of cement (tcement.Fatigue): cycles from rest to a load fraction f (tension over
    the peak cohesion) fail after N = ((f - e)/(1 - e))^(-m); damage adds up by Miner's rule."""

    exponent: Num = _f(8.0, "exponent m of the S-N line, dimensionless", gt=0, le=1e3)
    endurance: Num = _f(0.2, "endurance e: a load fraction under which cycles never damage, dimensionless "
                             "(0 to below 1)", ge=0, lt=1.0)
    hysteresis: Num = _f(0.02, "how far the load fraction must fall back from a peak (or rise from a valley) "
                               "for the counter to see a cycle, dimensionless", gt=0, lt=1.0)


class CementOverride(_Spec):
    """Cement parameters that replace the section's defaults (only those given)."""

    stiffness: Optional[Num] = _f(None, "cohesion slope, N/m", ge=0, le=1e9)
    damping: Optional[Num] = _f(None, "viscosity in zones 1-2, N*s/m", ge=0, le=1e6)
    compression_stiffness: Optional[Num] = _f(None, "zone-1 repulsion slope, N/m", ge=0, le=1e9)
    repulsion_stiffness: Optional[Num] = _f(None, "zone-3 repulsion slope, N/m", ge=0, le=1e9)
    peak_ratio: Optional[Num] = _f(None, "d_peak / d0, dimensionless", gt=1.0, le=10.0)
    break_ratio: Optional[Num] = _f(None, "d_break / d0, dimensionless", gt=1.0, le=10.0)
    free_ratio: Optional[Num] = _f(None, "d_free / d0, dimensionless", gt=1.0, le=10.0)
    fatigue: Optional[FatigueSpec] = _f(None, "fatigue of these links (default: the section's)")


class RegionSpec(CementOverride):
    """Weaken or reinforce the cement of selected links: those whose midpoint lies in ``box``
    and/or whose atoms are in ``groups`` / ``atoms`` (both ends, or one with ``any_atom``)."""

    box: Optional[tuple[Vec3, Vec3]] = _f(None, "[[x0, y0, z0], [x1, y1, z1]] corners, m")
    groups: Optional[list[str]] = _f(None, "atom groups made by the scene (e.g. column0, column0.atom3, "
                                           "wall0.row0, ceiling)")
    atoms: Optional[list[Int]] = _f(None, "atom ids (in the order the scene creates them, from 0)")
    any_atom: Bool = _f(False, "true: a link is selected when one of its atoms is selected")

    @model_validator(mode="after")
    def _selector(self):
        if self.box is None and self.groups is None and self.atoms is None:
            raise ValueError("a region needs box, groups or atoms")
        if self.box is not None and any(a > b for a, b in zip(self.box[0], self.box[1])):
            raise ValueError(f"box corners must be [low, high], got {list(map(list, self.box))}")
        return self


class CementSpec(CementLaw):
    enabled: Bool = _f(True, "false: no cement (a pile of loose atoms)")
    contact_distance: Optional[Num] = _f(None, "masses of different atoms closer than this are cemented, "
                                               "m (default 1.05 x the largest atom mesh)", gt=0, le=100.0)
    regions: list[RegionSpec] = _f([], "overrides for selected links (later regions win)")
    ceiling: Optional[CementOverride] = _f(None, "cement between a column's top and its ceiling "
                                                 "(default: the section's)")


# --------------------------------------------------------------------------- environment
class GroundSpec(_Spec):
    enabled: Bool = _f(True, "false: no ground")
    height: Num = _f(0.0, "height of the ground plane, m", ge=-1e4, le=1e4)
    stiffness: Num = _f(2.0e4, "bumper stiffness per mass, N/m", gt=0, le=1e9)
    damping: Num = _f(2.0, "bumper viscosity per mass, N*s/m", ge=0, le=1e6)
    radius: Optional[Num] = _f(None, "height above the plane at which a mass touches it, m "
                                     "(default: its collision radius)", ge=0, le=10.0)


class FrictionSpec(_Spec):
    static: Num = _f(0.6, "static dry-friction coefficient, dimensionless", ge=0, le=10.0)
    kinetic: Num = _f(0.5, "kinetic dry-friction coefficient, dimensionless", ge=0, le=10.0)

    @model_validator(mode="after")
    def _order(self):
        if self.kinetic > self.static:
            raise ValueError(f"kinetic ({self.kinetic}) must not exceed static ({self.static})")
        return self


class FoundationSpec(_Spec):
    """Masses fastened to the ground (the lego wall's lower row)."""

    groups: list[str] = _f([], "atom groups to fasten (e.g. wall0.row0)")
    anchor: str = _f("bottom", "which masses of each atom: an anchor group of the atom (bottom, top, ...) "
                               "or 'all'")
    stiffness: Optional[Num] = _f(None, "null: held fixed; else a spring to the ground, N/m", gt=0, le=1e9)
    damping: Num = _f(0.0, "viscosity of that spring, N*s/m", ge=0, le=1e6)


class PendulumSpec(_Spec):
    """The destroyer: a fixed pivot, a heavy bob on a stiff rod, released from an angle."""

    enabled: Bool = _f(True, "false: no pendulum")
    pivot: Pos3 = _f((0.0, 0.0, 0.5), "pivot position, m (each within +-1e4)")
    length: Num = _f(0.3, "rod length, m (1e-4 to 1e3)", ge=1e-4, le=1e3)
    bob_mass: Num = _f(1.0, "bob mass, kg", gt=0, le=1e6)
    bob_radius: Optional[Num] = _f(None, "contact radius of the bob, m (default: the collision radius)",
                                   gt=0, le=10.0)
    angle: Num = _f(30.0, "release angle from the vertical, degrees (the bob swings towards +direction)",
                    gt=-180, lt=180)
    direction: Union[Literal["x", "y", "-x", "-y"], Pos3] = _f(
        "x", "horizontal swing direction: x, y, -x, -y or a vector (each within +-1e4)")
    rod_stiffness: Optional[Num] = _f(None, "rod stiffness, N/m (default: stretch ~1e-4 L under 5 m g)",
                                      gt=0, le=1e12)
    hold: Bool = _f(True, "true: the bob is held at its release point until the settle stage ends")


class CollisionSpec(_Spec):
    enabled: Bool = _f(True, "false: atoms pass through each other (no contacts)")
    stiffness: Num = _f(5000.0, "contact buffer stiffness, N/m", gt=0, le=1e9)
    damping: Num = _f(0.2, "contact viscosity, N*s/m", ge=0, le=1e6)
    radius: Optional[Num] = _f(None, "contact radius of every mass, m (default: half the smallest mesh; 1e-7 "
                                     "to 10: the collision grid's cells are sized by it)", ge=1e-7, le=10.0)
    skin: Optional[Num] = _f(None, "grid rebuild margin, m (default: the contact radius; 1e-7 to 10)", ge=1e-7,
                             le=10.0)


class ShakerSpec(_Spec):
    """A shaking table: the ground and every fastened foundation move together by
    amplitude * sin(2 pi frequency (t - start) + phase), t the time since the release, the
    amplitude growing linearly from 0 over ``ramp`` (tcement.Sinusoid)."""

    amplitude: _bounded3(100.0) = _f((0.0, 0.0, 0.0), "displacement amplitude [ax, ay, az], m (each within +-100)")
    frequency: Num = _f(1.0, "frequency, Hz", gt=0, le=1e6)
    phase: Num = _f(0.0, "phase at the start, rad", ge=-1e3, le=1e3)
    start: Num = _f(0.0, "time after the release when the shaking starts, s", ge=0, le=1e5)
    ramp: Num = _f(0.0, "time over which the amplitude grows from 0 to full (and falls back to 0 before the "
                        "end of a duration), s", ge=0, le=1e5)
    duration: Optional[Num] = _f(None, "how long it shakes from its start, s (null: until the end)", gt=0, le=1e5)

    @model_validator(mode="after")
    def _ramps(self):
        if self.duration is not None and 2 * self.ramp > self.duration:
            raise ValueError(f"a ramp of {self.ramp} s up and {self.ramp} s down does not fit in a duration of "
                             f"{self.duration} s")
        return self


class EnvironmentSpec(_Spec):
    gravity: Pos3 = _f((0.0, 0.0, -9.81), "gravity, m/s^2 (each within +-1e4)")
    medium_damping: Num = _f(1e-4, "viscous drag of the medium on every mass, N*s/m", ge=0, le=1e6)
    ground: GroundSpec = _f(GroundSpec(), "the ground plane (one fixed mass underneath)")
    friction: Optional[FrictionSpec] = _f(None, "dry friction on the ground; null: none")
    foundations: Optional[FoundationSpec] = _f(None, "masses fastened to the ground; null: none")
    shaker: Optional[Union[ShakerSpec, list[ShakerSpec]]] = _f(
        None, "a shaking table moving the ground and the foundations: one shake, or a list of shakes added "
              "together (one after another with their own start and duration); null: none")
    pendulum: Optional[PendulumSpec] = _f(None, "the destroyer; null: none")
    collisions: CollisionSpec = _f(CollisionSpec(), "contacts between atoms (and with the bob)")


# --------------------------------------------------------------------------- simulation, output
class SimulationSpec(_Spec):
    dt: Num = _f(1e-4, "time step T, s (refused above the stability bound)", gt=0, le=1.0)
    duration: Num = _f(1.0, "simulated time after the construction stage, s", ge=0, le=1e5)
    settle_time: Num = _f(0.0, "construction stage: the atoms settle under gravity this long before the "
                               "cement sets, s", ge=0, le=1e4)
    settle_damping: Num = _f(0.0, "extra viscosity on every mass during the settle stage only "
                                  "(a mason's hand), N*s/m", ge=0, le=1e6)
    steps_per_launch: Int = _f(STEPS_PER_LAUNCH, "time steps fused into one launch of the parallel kernel "
                                                 "(unrolled: the compile time grows with it); the old name "
                                                 "substeps still works, with a deprecation note",
                               ge=1, le=MAX_SUBSTEPS)
    precision: Literal["f32", "f64"] = _f("f32", "floating-point precision of the simulation")
    anchors: Literal["shared", "per_mass"] = _f(
        "shared", "positions are anchor + offset: shared (one anchor at the scene's centre, free) or per_mass "
                  "(link lengths as precise as themselves wherever the masses are; ~20 % slower per link in f32)")
    arch: Literal["cpu", "vulkan", "cuda"] = _f("cpu", "Taichi backend")
    threads: Optional[Int] = _f(None, "CPU threads (default: all; 1 runs the steps serially)", ge=1, le=1024)
    execution: Literal["auto", "serial", "parallel"] = _f(
        "auto", "how the steps run on the CPU: serial (one thread, no dispatch cost: small scenes), parallel, "
                "or auto (threads=1 is serial, threads>=2 parallel, otherwise the faster of the two, timed "
                "on this scene)")
    seed: Int = _f(0, "random seed (piles)", ge=0, le=2**32 - 1)
    check_stability: Bool = _f(True, "refuse a dt over the scene's stability bound (false: run it anyway, to "
                                     "study a blow-up; the run stops at the first non-finite state)")


class CameraSpec(_Spec):
    position: Optional[Pos3] = _f(None, "camera position, m (default: automatic framing; each within +-1e4)")
    lookat: Optional[Pos3] = _f(None, "point looked at, m (default: the scene's centre; each within +-1e4)")
    direction: Optional[Pos3] = _f(None, "with no position: from the looked-at point towards the camera (any "
                                         "length), the distance then automatic (default: a 3/4 front view; each "
                                         "within +-1e4)")
    up: Vec3 = _f((0.0, 0.0, 1.0), "up vector")
    fov: Num = _f(40.0, "vertical field of view, degrees", gt=1, lt=179)

    @model_validator(mode="after")
    def _direction(self):
        if self.direction is None:
            return self
        if self.position is not None:
            raise ValueError("give position or direction, not both")
        d, u = self.direction, self.up
        norm_d = math.sqrt(sum(x * x for x in d))
        if norm_d == 0:
            raise ValueError("direction must not be zero")
        cross = (d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0])
        if math.sqrt(sum(x * x for x in cross)) <= 1e-9 * norm_d * max(1.0, math.sqrt(sum(x * x for x in u))):
            raise ValueError(f"direction {list(d)} must not be parallel to up {list(u)}")
        return self


#: The renderer's colour modes (tcement.render.drawing.SceneDrawing describes them).
COLOR_MODES = ("atom", "fragment", "cement_zone", "speed", "stretch", "damage")


class OutputSpec(_Spec):
    fps: Num = _f(25.0, "frames per second of simulated time: metrics, frames and the video's frames (the "
                        "paper's 25)", gt=0, le=10_000)
    playback_fps: Optional[Num] = _f(None, "frames per second the video plays at (default: fps); below fps "
                                           "it is slow motion, fps / playback_fps times slower", gt=0, le=1000)
    resolution: tuple[Int, Int] = _f((1280, 720), "frame size [width, height], pixels")
    camera: CameraSpec = _f(CameraSpec(), "camera (default: automatic, keeping every visible mass of every "
                                          "frame in the picture)")
    style: Literal["lines", "solid"] = _f("lines", "rendering style: masses and lines (the paper's) or solid")
    color_by: Optional[Literal[COLOR_MODES]] = _f(
        None, "colours: atom, fragment, cement_zone (each mass the zone of its most stretched cement link), "
              "speed, stretch (links by their strain) or damage (cement by its fatigue damage, 0 to 1); default "
              "fragment in the solid style, atom in lines")
    frames: Bool = _f(True, "write frames/frame_00000.png ...")
    video: Bool = _f(True, "write <name>.mp4")
    plots: Bool = _f(True, "write plots/*.png from the metrics")
    checkpoint_every: Int = _f(25, "save the full run state to checkpoint/ every this many frames, so a "
                                   "stopped run continues with `tcement run --resume DIR` (0: never); "
                                   "removed when the run ends well", ge=0, le=10**7)
    trajectory: Bool = _f(False, "write trajectory.h5 (HDF5: positions, velocities and fragments of every frame, "
                                 "link breaks), flushed each frame; `tcement export` turns it into USD, VTK or XYZ")

    @field_validator("resolution")
    @classmethod
    def _res(cls, v):
        if not all(16 <= x <= 8192 for x in v):
            raise ValueError(f"width and height must be in 16..8192 pixels, got {list(v)}")
        return v


def check_name(cls, v):
    """A run name names its output folder: 1-100 letters, digits, '_', '.', '-'."""
    if v is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", v):
        raise ValueError("a name is 1-100 letters, digits, '_', '.', '-' (it names a folder)")
    return v


class Config(_Spec):
    name: Optional[str] = _f(None, "run name: output folder renders/<name>/ (default: the file's stem)")
    description: str = _f("", "what the scene reproduces")
    scene: SceneSpec = _f(..., "what is built")
    cement: CementSpec = _f(CementSpec(), "the instantaneous cement set")
    environment: EnvironmentSpec = _f(EnvironmentSpec(), "gravity, medium, ground, destroyer, contacts")
    simulation: SimulationSpec = _f(SimulationSpec(), "time stepping")
    output: OutputSpec = _f(OutputSpec(), "what is written")

    _name = field_validator("name")(check_name)

    # filled by load_config (not part of the schema)
    _source: Optional[str] = None
    _lines: dict = {}
    _overrides: dict = {}  # key path -> the --set text that gave it


# --------------------------------------------------------------------------- size limits
_CATALOG_MASSES: dict = {}


def atom_mass_count(spec: AtomSpec) -> int:
    """Masses of one atom of ``spec`` (from the catalog's default atoms; a helix has ``n_masses``)."""
    if not _CATALOG_MASSES:
        from ..atoms import catalog

        _CATALOG_MASSES.update({name: make().n_masses for name, make in catalog().items()})
    if spec.type == "helix" and spec.n_masses is not None:
        return int(spec.n_masses)
    return int(_CATALOG_MASSES[spec.type])


def run_length(cfg: Config) -> tuple[float, float, float]:
    """(settle steps, steps per frame, frames) of a run of ``cfg``, counted as ``tcement.run`` does
    (floats: a silly config gives huge numbers or inf, never an exception)."""
    s, o = cfg.simulation, cfg.output
    settle = s.settle_time / s.dt
    per_frame = 1.0 / (o.fps * s.dt) if o.fps * s.dt > 0 else math.inf
    spf = max(1.0, float(round(per_frame))) if per_frame < 1e300 else math.inf
    if s.duration <= 0:
        frames = 0.0
    elif math.isinf(spf):
        frames = 1.0
    else:
        frames = float(max(1, math.ceil(s.duration / (spf * s.dt) - 1e-9)))
    return settle, spf, frames


def check_limits(cfg: Config) -> None:
    """Refuse, before anything is built, a scene or a run too big to be meant: more than
    MAX_MASSES masses, MAX_ATOMS atoms, MAX_FRAMES frames or MAX_STEPS time steps (ConfigError naming the key)."""
    total = total_atoms = 0
    for section in ("blocks", "columns", "walls", "piles"):
        for k, spec in enumerate(getattr(cfg.scene, section)):
            if section == "blocks":
                atoms, how = 1, "1 atom"
            elif section == "columns":
                atoms = spec.count + (1 if spec.ceiling else 0)
                how = f"count {spec.count}" + (" + the ceiling" if spec.ceiling else "") + f" = {atoms} atoms"
            elif section == "walls":
                atoms = spec.rows * spec.per_row
                how = f"rows x per_row = {spec.rows} x {spec.per_row} = {atoms} atoms"
            else:
                atoms, how = spec.count, f"count {spec.count}"
            per = atom_mass_count(spec.atom)
            n = atoms * per
            if n > MAX_MASSES:
                raise config_error(cfg, f"scene.{section}[{k}]",
                                   f"{how} of {per} masses ({spec.atom.type}) make {n} masses, more than the "
                                   f"{MAX_MASSES} a scene may have")
            if atoms > MAX_ATOMS:
                raise config_error(cfg, f"scene.{section}[{k}]",
                                   f"{how}, more than the {MAX_ATOMS} atoms a scene may have")
            total += n
            total_atoms += atoms
    if total > MAX_MASSES:
        raise config_error(cfg, "scene", f"the scene has {total} masses in all, more than the {MAX_MASSES} "
                                         "a scene may have")
    if total_atoms > MAX_ATOMS:
        raise config_error(cfg, "scene", f"the scene has {total_atoms} atoms in all, more than the {MAX_ATOMS} "
                                         "a scene may have")
    s, o = cfg.simulation, cfg.output
    settle, spf, frames = run_length(cfg)
    if spf > MAX_STEPS:  # even a run of no frame (duration 0) computes its steps per frame
        raise config_error(cfg, "simulation.dt", f"{s.dt:g} s at output.fps {o.fps:g} makes {spf:.4g} time steps per "
                                                 f"frame, more than the {MAX_STEPS} a run may have; use a larger dt "
                                                 "or a higher output.fps")
    if frames > MAX_FRAMES:
        raise config_error(cfg, "simulation.duration",
                           f"{s.duration:g} s at output.fps {o.fps:g} (dt {s.dt:g} s) makes {frames:.4g} frames, "
                           f"more than the {MAX_FRAMES} a run may have; shorten the run or lower output.fps")
    steps = settle + spf * frames
    if not steps <= MAX_STEPS:
        raise config_error(cfg, "simulation.dt",
                           f"{s.dt:g} s makes {steps:.4g} time steps ({settle:.4g} for simulation.settle_time "
                           f"{s.settle_time:g} s, {spf * frames:.4g} for simulation.duration {s.duration:g} s in "
                           f"whole frames of 1 / output.fps = 1 / {o.fps:g} s), more than the {MAX_STEPS} "
                           "a run may have; use a larger dt, a shorter run or a higher fps")
