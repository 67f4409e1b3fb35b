"""Scene configuration: the pydantic schema of a ``tcement`` YAML file, loading, ``--set``
overrides, and one-line errors.

Layout (every section is optional; unknown keys are rejected everywhere)::

    name: column_breaks_in_three      # default: the file's stem
    description: ...
    scene:        atoms placed one by one, columns, walls, piles (generators in tcement.scenes)
    cement:       the instantaneous cement set (+ region overrides to weaken / reinforce)
    environment:  gravity, medium, ground, friction, foundations, pendulum, ceiling, collisions
    simulation:   dt, duration, substeps, precision, arch, threads, seed, settle_time
    output:       fps, resolution, camera, style, frames, video

Units are SI (m, kg, s, N/m, N*s/m) unless a field says otherwise (angles are in degrees);
each field's description states its unit. ``load_config(path, overrides=["a.b=1"])`` returns a
validated :class:`Config`; every problem raises :class:`ConfigError` (a ``ValueError``) whose
message is one line naming the file, the YAML line where known, the dotted key path, the bad
value and what is allowed. Scenes and runs too big to be meant are refused before anything is
built (MAX_MASSES masses, MAX_ATOMS atoms, MAX_FRAMES frames, MAX_STEPS time steps; coordinates within
MAX_COORDINATE).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import yaml
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, field_validator,
                      model_validator)

__all__ = ["Config", "ConfigError", "load_config", "parse_config", "apply_overrides", "parse_override",
           "dump_config", "AtomSpec", "CementSpec", "RegionSpec", "ColumnSpec", "WallSpec", "PileSpec",
           "BlockSpec", "SceneSpec", "EnvironmentSpec", "SimulationSpec", "OutputSpec", "key_lines",
           "MAX_CONFIG_BYTES", "MAX_MASSES", "MAX_ATOMS", "MAX_FRAMES", "MAX_STEPS", "MAX_SUBSTEPS", "MAX_HELIX_MASSES",
           "MAX_COORDINATE"]

#: Config files larger than this are refused (a scene description is a few kB).
MAX_CONFIG_BYTES = 1_000_000
#: Largest scene and run a config may ask for: masses and atoms (counted from the scene section
#: before anything is built; placing atoms costs more than linear in their number), frames
#: (duration x fps), time steps (settle + run; the engine counts steps in 32 bits), steps fused in
#: one kernel (a static unroll: compile time grows with it), masses of a helix atom (its prestress
#: is a dense least-squares problem, cubic in the masses).
MAX_MASSES = 2_000_000
MAX_ATOMS = 10_000
MAX_FRAMES = 1_000_000
MAX_STEPS = 1_000_000_000
MAX_SUBSTEPS = 32
MAX_HELIX_MASSES = 500
#: YAML nesting / alias limits (refuse "billion laughs" style documents).
_MAX_DEPTH = 32
_MAX_NODES = 50_000


class ConfigError(ValueError):
    """A config problem; ``str(err)`` is one line: ``file:line: key.path: problem``."""

    def __init__(self, message: str, path: str | None = None, key: str | None = None,
                 line: int | None = None):
        super().__init__(message)
        self.path = path
        self.key = key
        self.line = line


# --------------------------------------------------------------------------- YAML
class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-4`` (no dot) as a float, like YAML 1.2 does, and reports a
    scalar it cannot convert (``!!float x``, a 5000-digit integer, ``2001-13-45``) as a YAML error
    at its line instead of a bare ValueError."""

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep=deep)
        except yaml.YAMLError:
            raise
        except (ValueError, TypeError, AttributeError, OverflowError, IndexError, KeyError) as e:
            tag = node.tag.rsplit(":", 1)[-1] if isinstance(node.tag, str) else "value"
            value = node.value if isinstance(node, yaml.ScalarNode) else f"<{type(node).__name__}>"
            digits = sum(ch.isdigit() for ch in value) if isinstance(value, str) else 0
            if tag == "int" and digits > 4000:
                why = f"an integer of {digits} digits is far too long"
            else:
                why = " ".join(str(e).split()) or type(e).__name__
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read the {tag} {_short(value)}: {why}", node.start_mark) from None


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def _check_tree(node, depth=0, count=None) -> None:
    """Refuse documents that are too deep or expand to too many nodes (alias bombs)."""
    count = [0] if count is None else count
    count[0] += 1
    if count[0] > _MAX_NODES:
        raise ConfigError(f"the document has more than {_MAX_NODES} YAML nodes (aliases expanded)")
    if depth > _MAX_DEPTH:
        raise ConfigError(f"the document is nested deeper than {_MAX_DEPTH} levels")
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            _check_tree(k, depth + 1, count)
            _check_tree(v, depth + 1, count)
    elif isinstance(node, yaml.SequenceNode):
        for v in node.value:
            _check_tree(v, depth + 1, count)


def _check_nesting(text: str) -> None:
    """Refuse a document nested far deeper than ``_MAX_DEPTH`` from its event stream (the parser
    is iterative: such a document never reaches the recursive composer)."""
    depth = 0
    for ev in yaml.parse(text, Loader=_Loader):
        if isinstance(ev, yaml.CollectionStartEvent):
            depth += 1
            if depth > _MAX_DEPTH + 1:
                raise ConfigError(f"the document is nested deeper than {_MAX_DEPTH} levels")
        elif isinstance(ev, yaml.CollectionEndEvent):
            depth -= 1


def key_lines(text: str) -> dict:
    """Map key paths (tuples of str / int) to 1-based YAML line numbers, from ``yaml.compose``.

    ``path`` gives the line of the value; ``path + ("<key>",)`` the line of the key itself.
    """
    out: dict = {}
    try:
        root = yaml.compose(text, Loader=_Loader)
    except yaml.YAMLError:
        return out

    def walk(node, path, seen):
        if id(node) in seen:
            return
        seen = seen | {id(node)}
        out.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                key = k.value if isinstance(k, yaml.ScalarNode) else str(k.value)
                out.setdefault(path + (key, "<key>"), k.start_mark.line + 1)
                walk(v, path + (key,), seen)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                walk(v, path + (i,), seen)

    if root is not None:
        walk(root, (), frozenset())
    return out


def _yaml_problem(err: yaml.YAMLError) -> tuple[str, int | None]:
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    line = mark.line + 1 if mark is not None else None
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    ctx = getattr(err, "context", None)
    msg = f"invalid YAML: {problem}" + (f" ({ctx})" if ctx else "")
    return " ".join(msg.split()), line


def _load_checked(text: str):
    """yaml.load after the nesting, node-count and alias checks (ConfigError / YAMLError)."""
    _check_nesting(text)
    node = yaml.compose(text, Loader=_Loader)
    if node is not None:
        _check_tree(node)
    return yaml.load(text, Loader=_Loader)


def load_yaml_text(text: str, source: str = "<string>"):
    """Parse YAML text into plain Python data (ConfigError on bad YAML)."""
    if len(text.encode("utf-8", "replace")) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{source}: the file is larger than {MAX_CONFIG_BYTES} bytes; "
                          "a scene config is a few kB", path=source)
    try:
        data = _load_checked(text)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}", path=source) from None
    except yaml.YAMLError as e:
        msg, line = _yaml_problem(e)
        where = f"{source}:{line}" if line else source
        raise ConfigError(f"{where}: {msg}", path=source, line=line) from None
    except RecursionError:
        raise ConfigError(f"{source}: the document is nested too deeply", path=source) from None
    return {} if data is None else data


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


class SceneSpec(_Spec):
    blocks: list[BlockSpec] = _f([], "atoms placed one by one")
    columns: list[ColumnSpec] = _f([], "columns of nested atoms")
    walls: list[WallSpec] = _f([], "walls of atoms")
    piles: list[PileSpec] = _f([], "random piles of atoms")

    @model_validator(mode="after")
    def _not_empty(self):
        if not (self.blocks or self.columns or self.walls or self.piles):
            raise ValueError("the scene is empty: give at least one of blocks, columns, walls, piles")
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

    @model_validator(mode="after")
    def _ratios(self):
        if not self.peak_ratio < self.break_ratio < self.free_ratio:
            raise ValueError(f"need 1 < peak_ratio < break_ratio < free_ratio, got {self.peak_ratio}, "
                             f"{self.break_ratio}, {self.free_ratio}")
        return self


class CementOverride(_Spec):
    """Cement parameters that replace the section's defaults (only those given)."""

    stiffness: Optional[Num] = _f(None, "cohesion slope, N/m", ge=0, le=1e9)
    damping: Optional[Num] = _f(None, "viscosity in zones 1-2, N*s/m", ge=0, le=1e6)
    compression_stiffness: Optional[Num] = _f(None, "zone-1 repulsion slope, N/m", ge=0, le=1e9)
    repulsion_stiffness: Optional[Num] = _f(None, "zone-3 repulsion slope, N/m", ge=0, le=1e9)
    peak_ratio: Optional[Num] = _f(None, "d_peak / d0, dimensionless", gt=1.0, le=10.0)
    break_ratio: Optional[Num] = _f(None, "d_break / d0, dimensionless", gt=1.0, le=10.0)
    free_ratio: Optional[Num] = _f(None, "d_free / d0, dimensionless", gt=1.0, le=10.0)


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
    skin: Optional[Num] = _f(None, "grid rebuild margin, m (default: half the radius; 1e-7 to 10)", ge=1e-7,
                             le=10.0)


class EnvironmentSpec(_Spec):
    gravity: Pos3 = _f((0.0, 0.0, -9.81), "gravity, m/s^2 (each within +-1e4)")
    medium_damping: Num = _f(1e-4, "viscous drag of the medium on every mass, N*s/m", ge=0, le=1e6)
    ground: GroundSpec = _f(GroundSpec(), "the ground plane (one fixed mass underneath)")
    friction: Optional[FrictionSpec] = _f(None, "dry friction on the ground; null: none")
    foundations: Optional[FoundationSpec] = _f(None, "masses fastened to the ground; null: none")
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
    substeps: Int = _f(9, "time steps fused into one kernel launch (unrolled: the compile time grows with it)",
                       ge=1, le=MAX_SUBSTEPS)
    precision: Literal["f32", "f64"] = _f("f32", "floating-point precision of the simulation")
    arch: Literal["cpu", "vulkan", "cuda"] = _f("cpu", "Taichi backend")
    threads: Optional[Int] = _f(None, "CPU threads (default: all)", ge=1, le=1024)
    seed: Int = _f(0, "random seed (piles)", ge=0, le=2**32 - 1)
    check_stability: Bool = _f(True, "refuse a dt over the scene's stability bound (false: run it anyway, to "
                                     "study a blow-up; the run stops at the first non-finite state)")


class CameraSpec(_Spec):
    position: Optional[Pos3] = _f(None, "camera position, m (default: automatic framing; each within +-1e4)")
    lookat: Optional[Pos3] = _f(None, "point looked at, m (default: the scene's centre; each within +-1e4)")
    up: Vec3 = _f((0.0, 0.0, 1.0), "up vector")
    fov: Num = _f(40.0, "vertical field of view, degrees", gt=1, lt=179)


class OutputSpec(_Spec):
    fps: Num = _f(25.0, "frames per second of metrics, frames and video (the paper's 25)", gt=0, le=10_000)
    resolution: tuple[Int, Int] = _f((1280, 720), "frame size [width, height], pixels")
    camera: CameraSpec = _f(CameraSpec(), "camera")
    style: Literal["lines", "solid"] = _f("lines", "rendering style: masses and lines (the paper's) or solid")
    frames: Bool = _f(True, "write frames/frame_00000.png ...")
    video: Bool = _f(True, "write <name>.mp4")
    plots: Bool = _f(True, "write plots/*.png from the metrics")
    checkpoint_every: Int = _f(25, "save the full run state to checkpoint/ every this many frames, so a "
                                   "stopped run continues with `tcement run --resume DIR` (0: never); "
                                   "removed when the run ends well", ge=0, le=10**7)

    @field_validator("resolution")
    @classmethod
    def _res(cls, v):
        if not all(16 <= x <= 8192 for x in v):
            raise ValueError(f"width and height must be in 16..8192 pixels, got {list(v)}")
        return v


class Config(_Spec):
    name: Optional[str] = _f(None, "run name: output folder renders/<name>/ (default: the file's stem)")
    description: str = _f("", "what the scene reproduces")
    scene: SceneSpec = _f(..., "what is built")
    cement: CementSpec = _f(CementSpec(), "the instantaneous cement set")
    environment: EnvironmentSpec = _f(EnvironmentSpec(), "gravity, medium, ground, destroyer, contacts")
    simulation: SimulationSpec = _f(SimulationSpec(), "time stepping")
    output: OutputSpec = _f(OutputSpec(), "what is written")

    @field_validator("name")
    @classmethod
    def _name(cls, v):
        if v is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", v):
            raise ValueError("a name is 1-100 letters, digits, '_', '.', '-' (it names a folder)")
        return v

    # filled by load_config (not part of the schema)
    _source: Optional[str] = None
    _lines: dict = {}
    _overrides: set = set()


# --------------------------------------------------------------------------- errors
def _fmt_path(loc) -> str:
    out = ""
    for p in loc:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out or "<top level>"


def _model_at(loc):
    """The pydantic model class reached by following ``loc`` from Config (or None)."""
    import typing

    cls = Config
    for p in loc:
        if isinstance(p, int):
            continue
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)) or p not in cls.model_fields:
            return None
        ann = cls.model_fields[p].annotation
        nxt = None
        stack = [ann]
        while stack:
            a = stack.pop()
            if isinstance(a, type) and issubclass(a, BaseModel):
                nxt = a
                break
            stack.extend(typing.get_args(a))
        cls = nxt
        if cls is None:
            return None
    return cls


def _allowed(loc, err) -> str:
    t = err.get("type", "")
    ctx = err.get("ctx") or {}
    if t == "extra_forbidden":
        cls = _model_at(loc[:-1])
        if cls is not None:
            return "allowed keys: " + ", ".join(cls.model_fields)
        return ""
    if t == "literal_error" and "expected" in ctx:
        return f"allowed: {ctx['expected']}"
    key = tuple(loc)
    while key and isinstance(key[-1], int):  # an item of a list or vector: the field's description
        key = key[:-1]
    cls = _model_at(key[:-1]) if key else None
    field = key[-1] if key else None
    if cls is not None and isinstance(field, str) and field in cls.model_fields:
        d = cls.model_fields[field].description
        if d:
            return f"expected {d}"
    return ""


def _short(v) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _line_for(lines: dict, loc, extra_key: bool) -> int | None:
    key = tuple(loc)
    if extra_key and key + ("<key>",) in lines:
        return lines[key + ("<key>",)]
    while key:
        if key in lines:
            return lines[key]
        key = key[:-1]
    return None


def _key_loc(loc, data) -> tuple:
    """``loc`` of a pydantic error without the union branch / function names pydantic puts in it
    (``function-after[...]``, ``tuple[...]``, ``'x'``): an entry is kept when it is a key (or
    index) of the data at that point, or looks like a key."""
    out = []
    node = data
    for p in loc:
        if isinstance(node, dict) and isinstance(p, (str, int)) and p in node:
            out.append(p)
            node = node[p]
        elif isinstance(node, (list, tuple)) and isinstance(p, int) and 0 <= p < len(node):
            out.append(p)
            node = node[p]
        elif isinstance(p, int) or not re.search(r"[\[\]()'-]", str(p)):
            out.append(p)
            node = None
    return tuple(out)


def format_validation_error(exc: ValidationError, source: str, lines: dict, overridden=(), data=None) -> str:
    errs = exc.errors(include_url=False)
    msgs = []
    seen = set()
    first_line = None
    for e in errs:
        loc = _key_loc(tuple(e.get("loc", ())), data)
        t = e.get("type", "")
        short_list = t == "missing" and loc and isinstance(loc[-1], int)  # a short list for a fixed-length tuple
        path = _fmt_path(loc[:-1] if short_list else loc)
        if path in seen:
            continue
        seen.add(path)
        msg = e.get("msg", "invalid")
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        line = _line_for(lines, loc, t == "extra_forbidden")
        if first_line is None:
            first_line = line
        if t == "extra_forbidden":
            text = f"{path}: unknown key {_short(str(loc[-1]) if loc else '?')}"
        elif short_list:
            text = f"{path}: too few items, item {loc[-1]} is missing"
        elif t == "missing":
            text = f"{path}: required key missing"
        else:
            text = f"{path}: {msg} (got {_short(e.get('input'))})"
        allowed = _allowed(loc, e)
        if allowed and t != "missing":
            text += f"; {allowed}"
        if any(path == o or path.startswith((o + ".", o + "[")) for o in overridden):
            text += " [from --set]"
        msgs.append((line, text))
    line, text = msgs[0]
    where = f"{source}:{line}" if line else source
    more = ""
    if len(msgs) > 1:
        rest = ", ".join(t.split(":")[0] for _, t in msgs[1:4])
        more = f" (and {len(msgs) - 1} more: {rest}{', ...' if len(msgs) > 4 else ''})"
    return f"{where}: {text}{more}"


# --------------------------------------------------------------------------- overrides
def parse_override(text: str) -> tuple[list, Any]:
    """``"simulation.dt=1e-4"`` -> (["simulation", "dt"], 0.0001). The value is a YAML scalar
    (or flow list/mapping: ``output.resolution=[640, 360]``); list items by index: ``scene.columns.0.count=5``."""
    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"--set {_short(text)}: expected key.path=value")
    key, _, raw = text.partition("=")
    key = key.strip()
    if not key or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.([A-Za-z_][A-Za-z0-9_]*|[0-9]{1,9}))*", key):
        raise ConfigError(f"--set {_short(text)}: bad key path {_short(key)} (expected names and list indices "
                          "joined by dots, e.g. simulation.duration or scene.columns.0.count)")
    value = None
    if raw.strip():
        try:
            value = _load_checked(raw)
        except ConfigError as e:
            raise ConfigError(f"--set {key}: the value {_short(raw)}: {e}") from None
        except yaml.YAMLError as e:
            raise ConfigError(f"--set {key}: cannot parse value {_short(raw)}: {_yaml_problem(e)[0]}") from None
        except RecursionError:
            raise ConfigError(f"--set {key}: the value {_short(raw)} is nested too deeply") from None
    parts: list = [int(p) if p.isdigit() else p for p in key.split(".")]
    return parts, value


def apply_overrides(data: dict, overrides) -> tuple[dict, set]:
    """Apply ``key.path=value`` strings to the raw config dict (in place). Returns (data, paths)."""
    paths = set()
    for text in overrides or ():
        parts, value = parse_override(text)
        node = data
        for i, p in enumerate(parts[:-1]):
            nxt = parts[i + 1]
            if isinstance(p, int):
                if not isinstance(node, list) or p >= len(node):
                    raise ConfigError(f"--set {_short(text)}: {_fmt_path(parts[:i + 1])} does not exist")
                node = node[p]
            else:
                if not isinstance(node, dict):
                    raise ConfigError(f"--set {_short(text)}: {_fmt_path(parts[:i])} is not a mapping")
                if node.get(p) is None:
                    node[p] = [] if isinstance(nxt, int) else {}
                node = node[p]
        last = parts[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise ConfigError(f"--set {_short(text)}: {_fmt_path(parts)} does not exist")
            node[last] = value
        else:
            if not isinstance(node, dict):
                raise ConfigError(f"--set {_short(text)}: {_fmt_path(parts[:-1])} is not a mapping")
            node[last] = value
        paths.add(_fmt_path(parts))
    return data, paths


# --------------------------------------------------------------------------- size limits
_CATALOG_MASSES: dict = {}


def atom_mass_count(spec: AtomSpec) -> int:
    """Masses of one atom of ``spec`` (from the catalog's default atoms; a helix has ``n_masses``)."""
    if not _CATALOG_MASSES:
        from .atoms import catalog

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


# --------------------------------------------------------------------------- loading
def parse_config(data, source: str = "<config>", lines: dict | None = None, overrides=()) -> Config:
    """Validate plain data (a dict from YAML) into a :class:`Config`."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of sections (scene, cement, "
                          f"environment, simulation, output), got {type(data).__name__}", path=source)
    data = dict(data)
    data, opaths = apply_overrides(data, overrides)
    try:
        cfg = Config.model_validate(data)
    except ValidationError as e:
        raise ConfigError(format_validation_error(e, source, lines or {}, opaths, data), path=source) from None
    cfg._source = source
    cfg._lines = lines or {}
    cfg._overrides = set(opaths)
    check_limits(cfg)
    if cfg.name is None:
        stem = Path(source).stem if source and not source.startswith("<") else "scene"
        cfg.name = re.sub(r"[^A-Za-z0-9_.-]", "_", stem) or "scene"
    return cfg


def load_config(path, overrides=()) -> Config:
    """Read, override and validate a YAML config. ``overrides``: ``["simulation.duration=0.5", ...]``.

    Raises :class:`ConfigError` (one line) for a missing file, bad YAML or a bad value."""
    p = Path(path)
    src = str(path)
    if not p.exists():
        raise ConfigError(f"{src}: no such file", path=src)
    if not p.is_file():
        raise ConfigError(f"{src}: not a file", path=src)
    size = p.stat().st_size
    if size > MAX_CONFIG_BYTES:
        raise ConfigError(f"{src}: the file is {size} bytes, more than the {MAX_CONFIG_BYTES} allowed", path=src)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{src}: not UTF-8 text ({e.reason} at byte {e.start})", path=src) from None
    except OSError as e:
        raise ConfigError(f"{src}: cannot read: {e.strerror}", path=src) from None
    data = load_yaml_text(text, src)
    return parse_config(data, src, key_lines(text), overrides)


def config_error(cfg: Config | None, key: str, message: str) -> ConfigError:
    """A ConfigError about ``key`` (dotted path, list items as [i]) of a loaded config, with its line."""
    src = getattr(cfg, "_source", None) or "<config>"
    lines = getattr(cfg, "_lines", None) or {}
    loc = []
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", key):
        loc.append(int(part[1:-1]) if part.startswith("[") else part)
    line = _line_for(lines, tuple(loc), False)
    where = f"{src}:{line}" if line else src
    over = getattr(cfg, "_overrides", None) or set()
    tag = " [from --set]" if any(o == key or o.startswith((key + ".", key + "[")) or key.startswith((o + ".", o + "["))
                                 for o in over) else ""
    return ConfigError(f"{where}: {key}: {message}{tag}", path=src, key=key, line=line)


def dump_config(cfg: Config, extra: dict | None = None) -> str:
    """The resolved config as YAML (every default written out), with ``extra`` keys first as comments."""
    data = cfg.model_dump(mode="json")
    head = ""
    for k, v in (extra or {}).items():
        head += f"# {k}: {v}\n"
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
