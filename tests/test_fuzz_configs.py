"""Property-based fuzzing of the config loader and the command line (issue "Reliability of runs").

Hundreds of random and mutated configs go through ``tcement validate`` and a few dozen small ones
through ``tcement run ... --no-video --quiet``, called in-process (``tcement.cli.main``). Each one
must either succeed (exit 0) or exit non-zero with one error line on stderr, starting with
``tcement: error:``: for bad input (exit 2) that line is all of stderr and names the config file
or the ``--set`` option at fault. Never a traceback, never an ``internal error`` (that is a bug),
never a Python warning on the way to an error, never a hang (a watchdog interrupts a call that
takes too long). Configs asking for a huge scene or run are refused at once, naming the key and
the limit. Strategies: (a) mutations of the five shipped configs (keys dropped, values replaced by
scalars of other types, unknown keys, lists made longer or shorter, subtrees moved); (b) random
YAML text (random bytes, truncated and corrupted files, wrong top-level types, deep nesting,
anchors and aliases, tags, huge numbers); (c) random ``--set key.path=value`` options.

Hypothesis runs derandomized (the same examples on every machine) with no example database.
"""

from __future__ import annotations

import contextlib
import copy
import io
import itertools
import math
import os
import re
import signal
import time
import typing
import warnings
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from tcement import config as C
from tcement.cli import main

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "configs").glob("*.yaml"))
SHIPPED_TEXT = [p.read_text() for p in SHIPPED]
SHIPPED_DATA = [C.load_yaml_text(t, str(p)) for p, t in zip(SHIPPED, SHIPPED_TEXT)]

#: Wall-clock limits of one call (s): a call that takes longer counts as a hang.
VALIDATE_LIMIT = 30.0
RUN_LIMIT = 120.0

FUZZ = dict(deadline=None, derandomize=True, database=None, print_blob=False,
            phases=(Phase.explicit, Phase.generate, Phase.shrink),
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much,
                                   HealthCheck.function_scoped_fixture, HealthCheck.large_base_example])


# --------------------------------------------------------------------------- calling the CLI
class Hang(BaseException):
    """Raised by the watchdog; a BaseException so that main() cannot turn it into an error line."""


@contextlib.contextmanager
def watchdog(seconds: float):
    def fire(signum, frame):
        raise Hang(f"no answer after {seconds:g} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def call(argv, limit: float):
    """Run ``tcement argv`` in-process: (exit code, stdout, stderr). Python warnings raised during
    the call are added to stderr as the command line would print them (pytest would swallow them)."""
    out, err = io.StringIO(), io.StringIO()
    debug = os.environ.pop("TCEMENT_DEBUG", None)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with watchdog(limit), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                rc = main([str(a) for a in argv])
    finally:
        if debug is not None:
            os.environ["TCEMENT_DEBUG"] = debug
    shown = "".join(f"{w.filename}:{w.lineno}: {w.category.__name__}: {w.message}\n" for w in caught)
    return rc, out.getvalue(), shown + err.getvalue()


def check_outcome(argv, config_path, rc, out, err, ok_codes=(0,), error_codes=(2,)):
    """Success, or one clean error line.

    Exit 2 (bad input): stderr is that one line, and it names the config file or the --set option
    at fault. Exit 1 (a run that failed, e.g. a blow-up): the error is one line, the last one;
    ``tcement run`` may log before it where the partial outputs are."""
    what = f"tcement {' '.join(map(str, argv))[:300]}"
    assert isinstance(rc, int), (what, rc)
    assert "Traceback" not in out + err, (what, err[-3000:])
    if rc in ok_codes:
        return None
    assert rc in error_codes, (what, rc, err[-2000:])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert not [ln for ln in lines if "Warning: " in ln], (what, "a warning on the way to the error", err[-3000:])
    errors = [ln for ln in lines if "error:" in ln]
    assert len(errors) == 1 and lines and lines[-1] == errors[0], (what, "not one error line, last", err[-3000:])
    line = errors[0]
    assert line.startswith("tcement: error: "), (what, line)
    assert "internal error" not in line, (what, line)
    if rc == 2:
        assert len(lines) == 1, (what, "stderr is not one line", err[-3000:])
        assert str(config_path) in line or "--set" in line, (what, "the error names neither the file nor --set",
                                                             line)
    return line


class Files:
    """Fresh file and folder names in one temporary folder (hypothesis shares fixtures between examples)."""

    def __init__(self, root: Path):
        self.root = root
        self.n = itertools.count()

    def write(self, content, suffix=".yaml") -> Path:
        p = self.root / f"c{next(self.n)}{suffix}"
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content, encoding="utf-8", errors="surrogatepass")
        return p

    def folder(self) -> Path:
        return self.root / f"out{next(self.n)}"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return Files(tmp_path_factory.mktemp("fuzz"))


def dump(data) -> str:
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=120)


# --------------------------------------------------------------------------- values
#: Scalars and containers of the wrong type, sign or size.
WEIRD_VALUES = [0, -1, -0.5, 1e-300, -1e-300, 1e300, -1e300, 10 ** 30, 10 ** 400, -(10 ** 400), 2 ** 31, 2 ** 63,
                float("nan"), float("inf"), float("-inf"), "nan", "inf", "-inf", ".nan", ".inf", "", " ", "0",
                "1e-4", "true", "null", "x" * 300, "\u00e9\u4e2d\U0001f600", None, True, False, [], {}, [[]], [None],
                [1, 2], [1, 2, 3, 4], [0.0, 0.0, 0.0], [[0, 0, 0], [1, 1, 1]], [[1, 1, 1], [0, 0, 0]],
                {"a": 1}, {"type": "cube"}, {"x": {"y": {"z": []}}}, "cube", "lego", "helix", "hex_triple", "f64",
                "all", "bottom", "x", "-x", "wall0.row0", "column0.atom3", "block0", "ceiling"]
weird = st.one_of(
    st.sampled_from(WEIRD_VALUES),
    st.integers(min_value=-(10 ** 12), max_value=10 ** 12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.lists(st.one_of(st.integers(-5, 5), st.floats(-10, 10), st.none(), st.text(max_size=3)), max_size=5),
    st.dictionaries(st.text(max_size=6), st.one_of(st.integers(-5, 5), st.text(max_size=4), st.none()),
                    max_size=3),
)
FACTORS = [0.0, -1.0, 0.1, 0.5, 0.9, 1.1, 2.0, 10.0, 1000.0]


def plausible(value):
    """A value near ``value`` of the same type (a scaled number, a flipped boolean, ...)."""
    if isinstance(value, bool):
        return st.just(not value)
    if isinstance(value, int):
        return st.sampled_from([value - 1, value + 1, 2 * value, value // 2, 0, -value, 3 * value + 1])
    if isinstance(value, float):
        return st.sampled_from(FACTORS).map(lambda f: value * f)
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                 for v in value):
        return st.lists(st.sampled_from(FACTORS), min_size=len(value), max_size=len(value)).map(
            lambda fs: [v * f for v, f in zip(value, fs)])
    if isinstance(value, str):
        choices = list(C.ATOM_TYPES) + [
            "f32", "f64", "cpu", "lines", "solid", "x", "y", "-x", "-y", "bottom", "top", "all", "key",
            "column0", "column0.atom3", "wall0.row0", "block0", "block1", "ceiling", "nowhere"]
        return st.sampled_from(choices)
    return weird


# --------------------------------------------------------------------------- tree mutations
def paths(node, here=()):
    """Every path (tuple of keys / indices) in a tree of dicts and lists, the root first."""
    out = [here]
    if isinstance(node, dict):
        for k, v in node.items():
            out += paths(v, here + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += paths(v, here + (i,))
    return out


def get(node, path):
    for p in path:
        node = node[p]
    return node


def put(root, path, value):
    if not path:
        return value
    get(root, path[:-1])[path[-1]] = value
    return root


ALL_EDITS = ("drop", "replace", "replace", "replace", "unknown", "list", "move")


def mutate(data, draw, n_ops, value_for, protected=(), edits=ALL_EDITS):
    """Apply ``n_ops`` random edits to a deep copy of ``data`` (hypothesis ``draw``)."""
    data = copy.deepcopy(data)
    for _ in range(n_ops):
        ps = [p for p in paths(data) if not any(p[:len(q)] == q for q in protected)]
        if not ps:
            break
        op = draw(st.sampled_from(edits))
        if op == "drop":
            cands = [p for p in ps if p]
            if cands:
                p = draw(st.sampled_from(cands))
                del get(data, p[:-1])[p[-1]]
        elif op == "replace":
            p = draw(st.sampled_from(ps))
            data = put(data, p, copy.deepcopy(draw(value_for(get(data, p)))))  # WEIRD_VALUES are shared
        elif op == "unknown":
            maps = [p for p in ps if isinstance(get(data, p), dict)]
            if maps:
                p = draw(st.sampled_from(maps))
                key = draw(st.one_of(st.sampled_from(["colour", "dtt", "Scene", "blocks", "count", "type", "1", ""]),
                                     st.text(max_size=8)))
                get(data, p)[key] = copy.deepcopy(draw(weird))
        elif op == "list":
            lists = [p for p in ps if isinstance(get(data, p), list)]
            if lists:
                p = draw(st.sampled_from(lists))
                lst = get(data, p)
                how = draw(st.sampled_from(["empty", "truncate", "duplicate", "append"]))
                if how == "empty":
                    lst.clear()
                elif how == "truncate" and lst:
                    del lst[draw(st.integers(0, len(lst) - 1)):]
                elif how == "duplicate" and lst:
                    lst.append(copy.deepcopy(lst[draw(st.integers(0, len(lst) - 1))]))
                else:
                    lst.append(copy.deepcopy(draw(weird)))
        else:  # move: a subtree copied somewhere else (types and shapes from other sections)
            src = draw(st.sampled_from(ps))
            dst = draw(st.sampled_from(ps))
            data = put(data, dst, copy.deepcopy(get(data, src)))
    return data


def value_for_validate(old):
    return st.one_of(weird, plausible(old))


# --------------------------------------------------------------------------- (a) mutated shipped configs
@settings(max_examples=300, **FUZZ)
@given(data=st.data())
def test_validate_survives_mutated_shipped_configs(files, data):
    i = data.draw(st.integers(0, len(SHIPPED_DATA) - 1), label="config")
    n_ops = data.draw(st.integers(1, 4), label="edits")
    mutated = mutate(SHIPPED_DATA[i], data.draw, n_ops, value_for_validate)
    p = files.write(dump(mutated))
    argv = ["validate", p]
    check_outcome(argv, p, *call(argv, VALIDATE_LIMIT))


# --------------------------------------------------------------------------- (b) random YAML text
def _bomb(width, depth):
    lines = ["a0: &a0 [" + ", ".join(["x"] * width) + "]"]
    for d in range(1, depth + 1):
        lines.append(f"a{d}: &a{d} [" + ", ".join([f"*a{d - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


TOP_LEVEL = ["- a\n- b\n", "42\n", "'scene'\n", "null\n", "~\n", "[]\n", "{}\n", "scene\n", "--- |\n  text\n",
             "!!binary aGVsbG8=\n", "2001-12-14\n", "true\n", ".nan\n", "---\n...\n", "--- 1\n--- 2\n",
             "\ufeffscene: 1\n",
             "scene: {blocks: [{atom: {type: cube}}]}\n---\nscene: {}\n"]
ODD = ["scene: &s {blocks: [{atom: *s}]}\n", "scene: &s [*s]\n", "a: &a [*a]\nscene: *a\n", "scene: *nope\n",
       "scene:\n  <<: [1, 2]\n", "x: &x 1\nscene:\n  <<: *x\n", "scene: !!python/object/apply:os.system ['true']\n",
       "scene: !!python/name:os.system\n", "scene: !!set {a, b}\n", "scene: !!omap [a: 1, b: 2]\n",
       "scene: !!float 'x'\n", "scene: !!int '0x'\n", "scene: !!timestamp 'x'\n", "scene: !custom 1\n",
       "scene:\n  blocks:\n    - atom: {type: cube}\nscene: {}\n", "? [a, b]\n: 1\n", "1: 2\n", "null: 1\n",
       "scene: {blocks: [{1: 2}]}\n", "scene: {blocks: [{atom: {type: cube, 0: 1}}]}\n", "scene:\n\tblocks: []\n",
       "scene: \x00\n", "scene: 'unterminated\n", "scene: [1, 2\n", "scene: {a: }\n", "scene:\n  - a\n  b: 1\n",
       "scene: {blocks: [{atom: {type: cube}, position: 2001-01-01}]}\n",
       "scene: {blocks: [{atom: {type: cube}}]}\nsimulation: {dt: 190:20:30}\n",
       "scene: {blocks: [{atom: {type: cube}}]}\nsimulation: {dt: 0x1f, duration: 0o17}\n",
       "scene: {blocks: [{atom: {type: cube}}]}\nname: ../../etc\n",
       "scene: {blocks: [{atom: {type: cube}}]}\nname: " + "n" * 300 + "\n",
       "scene: {blocks: [{atom: {type: cube, mass: " + "9" * 5000 + "}}]}\n",
       "scene: {blocks: [{atom: {type: cube, mass: " + "9" * 400 + "}}]}\n",
       "scene: {blocks: [{atom: {type: cube, mass: 1e400}}]}\n",
       "scene: {blocks: [{atom: {type: cube, mass: -" + "9" * 400 + ".5}}]}\n",
       "scene: {columns: [{count: " + "9" * 400 + "}]}\n",
       # keys that look like the union-branch names pydantic puts in error locations
       "): 0\nscene: {blocks: [{atom: {type: cube}}]}\n", "-- 1275 masses: 24 x 53\n",
       "scene: {blocks: [{atom: {type: cube}, 'x-y': 1, \"f[0]\": 2}]}\n",
       "scene: {blocks: [{atom: {type: cube}}]}\nenvironment: {pendulum: {direction: {'tuple[x]': 1}}}\n"]


@pytest.mark.parametrize("text", TOP_LEVEL + ODD)
def test_validate_survives_odd_yaml(files, text):
    p = files.write(text)
    argv = ["validate", p]
    check_outcome(argv, p, *call(argv, VALIDATE_LIMIT))


@st.composite
def yaml_texts(draw):
    kind = draw(st.sampled_from(["bytes", "text", "truncated", "corrupted", "lines", "top", "odd", "deep_flow",
                                 "deep_block", "bomb", "recursive"]))
    if kind == "bytes":
        return draw(st.binary(max_size=300))
    if kind == "text":
        return draw(st.text(max_size=300))
    shipped = draw(st.sampled_from(SHIPPED_TEXT))
    if kind == "truncated":
        return shipped[:draw(st.integers(0, len(shipped)))]
    if kind == "corrupted":
        k = draw(st.integers(1, 5))
        chars = list(shipped)
        for _ in range(k):
            at = draw(st.integers(0, len(chars) - 1))
            chars[at] = draw(st.sampled_from(list(":-[]{}&*!|>'\"#%@`\t\n ,?") + ["\x00", "\ufeff", "9", "e"]))
        return "".join(chars)
    if kind == "lines":  # lines dropped, duplicated or swapped
        lines = shipped.splitlines(keepends=True)
        for _ in range(draw(st.integers(1, 4))):
            a, b = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            how = draw(st.sampled_from(["drop", "dup", "swap", "indent"]))
            if how == "drop" and len(lines) > 1:
                del lines[a]
            elif how == "dup":
                lines.insert(b, lines[a])
            elif how == "swap":
                lines[a], lines[b] = lines[b], lines[a]
            else:
                lines[a] = "  " + lines[a]
        return "".join(lines)
    if kind == "top":
        return draw(st.sampled_from(TOP_LEVEL))
    if kind == "odd":
        return draw(st.sampled_from(ODD))
    if kind == "deep_flow":
        n = draw(st.integers(1, 4000))
        o, c = draw(st.sampled_from([("[", "]"), ("{a: ", "}")]))
        return "scene: " + o * n + c * n + "\n"
    if kind == "deep_block":
        n = draw(st.integers(1, 400))
        return "".join("  " * i + f"k{i}:\n" for i in range(n)) + "  " * n + "v\n"
    if kind == "bomb":
        return _bomb(draw(st.integers(1, 12)), draw(st.integers(1, 9))) + "scene: *a0\n"
    # recursive alias chains
    n = draw(st.integers(1, 50))
    return "x: &x [" + ", ".join(["*x"] * n) + "]\nscene: {blocks: *x}\n"


@settings(max_examples=300, **FUZZ)
@given(text=yaml_texts())
def test_validate_survives_random_yaml_text(files, text):
    p = files.write(text)
    argv = ["validate", p]
    check_outcome(argv, p, *call(argv, VALIDATE_LIMIT))


# --------------------------------------------------------------------------- (c) random --set options
def schema_paths(model=C.Config, here=""):
    """Dotted key paths of the schema (the first item of every list), leaves and sections."""
    out = []
    for name, f in model.model_fields.items():
        key = f"{here}.{name}" if here else name
        out.append(key)
        stack, sub, is_list = [f.annotation], None, False
        while stack:
            a = stack.pop()
            if typing.get_origin(a) is list:
                is_list = True
            if isinstance(a, type) and issubclass(a, BaseModel):
                sub = a
                break
            stack.extend(typing.get_args(a))
        if sub is not None:
            out += schema_paths(sub, f"{key}.0" if is_list else key)
    return out


SCHEMA_PATHS = schema_paths()
SET_VALUES = ["", " ", "nan", ".nan", ".inf", "-.inf", "-1", "0", "1e400", "9" * 5000, "-" + "9" * 400, "[1, 2",
              "{a: }", "*a", "&a [*a]", "[" * 3000 + "]" * 3000, "{a: " * 2000 + "1" + "}" * 2000,
              "!!python/name:os.system", "!!binary x", "2001-01-01", "[1, 2, 3]", "[0, 0, 0]", "[[0, 0, 0], [1, 1, 1]]",
              "{}", "[]", "null", "~",
              "true", "false", "f64", "'x'", "\"unterminated", "a: b: c", "- a", "? a", "|\n  x", "\t", "\x00",
              "%TAG", "@x", "`x", "1:2:3", "0x10", "1_000", "=", "==", "cube", "helix", "lego", "hex_triple",
              "{type: helix, n_masses: 100000}", "{rows: 1000, per_row: 1000}", "[{atom: {type: cube}}]",
              "[{atom: {type: lath}, count: 3}]", "{groups: [block0], anchor: end}", "{direction: [0, 0, 1]}",
              "{direction: [1e308, 1e308, 0]}", "[1e300, 0, 0]", "[-1e300, 1e300, 0]", "[0, 0, -1e300]",
              _bomb(8, 6).replace("\n", ", ").join("{}")]
set_key = st.one_of(st.sampled_from(SCHEMA_PATHS),
                    st.sampled_from(SCHEMA_PATHS).map(lambda k: k.replace(".0", ".7")),
                    st.sampled_from(SCHEMA_PATHS).map(lambda k: k + ".x"),
                    st.text(alphabet="abc._019-[] ", max_size=12))
set_value = st.one_of(st.sampled_from(SET_VALUES), st.text(max_size=20), st.integers().map(str),
                      st.floats().map(repr), weird.map(lambda v: yaml.safe_dump(v, default_flow_style=True).strip()))
set_option = st.one_of(st.tuples(set_key, set_value).map(lambda kv: f"{kv[0]}={kv[1]}"),
                       st.sampled_from(["", "=", "simulation.dt", "=1", ".a=1", "a..b=1", "scene.blocks.-1=1"]))
SMALL = """scene:
  blocks:
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.0, 0.0, 0.05]
    - atom: {type: cube, mesh: 0.02, mass: 0.01, stiffness: 2000, damping: 0.5}
      position: [0.0, 0.0, 0.071]
      group: top
environment:
  friction: {static: 0.6, kinetic: 0.5}
  pendulum: {pivot: [-0.1, 0.0, 0.4], length: 0.3, bob_mass: 1.0, angle: 30}
simulation: {dt: 2.0e-4, duration: 0.002}
"""
ODD_SETS = ["scene.blocks.0.atom.mass=" + "9" * 5000, "scene.blocks.0.atom.mass=" + "9" * 400,
            "scene.blocks.0.atom.mass=" + "[" * 3000 + "]" * 3000, "scene=" + "{a: " * 2000 + "1" + "}" * 2000,
            "scene.blocks." + "9" * 5000 + ".atom.mass=1", "scene.blocks.99999999999.atom=1",
            "scene.blocks=&a [*a]", "scene.blocks.0=&a {atom: *a}", "description=|\n  two\n  lines",
            "simulation=" + _bomb(10, 7).replace("\n", ", ").join("{}"), "name=a\nb", "scene.blocks.0.atom.mass",
            "=1", "scene..blocks=1", "scene.blocks.0.position=[0, 1e300, 0]", "scene.blocks.0.rotation=[0, 0, 1e300]",
            "scene.blocks.0.velocity=[1e300, 0, 0]", "environment.gravity=[0, 0, -1e300]",
            "environment.pendulum.direction=[1e308, 1e308, 0]", "environment.pendulum.pivot=[0, -1e300, 0]",
            "scene.blocks.1=null", "scene.blocks.1.position=[0, 0, 0.05]", "scene.blocks.1.atom.mesh=1e-300",
            "scene.blocks.0.atom={type: helix, n_masses: 4}", "environment.foundations={groups: [top], anchor: end}",
            "scene.piles=[{atom: {type: helix, n_masses: 20}}, {atom: {type: helix, n_masses: 30}}]",
            "simulation.duration=1e5", "output.fps=1e-300", "simulation.dt=1e-300",
            "environment.pendulum.length=6.097406610342666e-51", "environment.collisions.radius=1e-300",
            "environment.collisions.skin=1e-300", "cement.contact_distance=1e-300"]


@pytest.mark.parametrize("option", ODD_SETS)
def test_validate_survives_odd_set_options(files, option):
    p = files.write(SMALL)
    argv = ["validate", p, f"--set={option}"]
    check_outcome(argv, p, *call(argv, VALIDATE_LIMIT))


@settings(max_examples=250, **FUZZ)
@given(base=st.sampled_from([SMALL] + SHIPPED_TEXT[:1] + SHIPPED_TEXT[-1:]),
       sets=st.lists(set_option, min_size=1, max_size=4))
def test_validate_survives_random_set_options(files, base, sets):
    p = files.write(base)
    argv = ["validate", p] + [f"--set={s}" for s in sets]
    check_outcome(argv, p, *call(argv, VALIDATE_LIMIT))


# --------------------------------------------------------------------------- run: small scenes only
RUN_BASES = [
    # two cubes, cement, a pendulum, friction, a foundation
    {"name": "fuzz_cubes",
     "scene": {"blocks": [
         {"atom": {"type": "cube", "mesh": 0.02, "mass": 0.01, "stiffness": 2000, "damping": 0.5},
          "position": [0.0, 0.0, 0.0099]},
         {"atom": {"type": "cube", "mesh": 0.02, "mass": 0.01, "stiffness": 2000, "damping": 0.5},
          "position": [0.0, 0.0, 0.0499], "group": "top"}]},
     "cement": {"stiffness": 2000, "damping": 0.2, "contact_distance": 0.021,
                "regions": [{"groups": ["top"], "stiffness": 4000}]},
     "environment": {"friction": {"static": 0.6, "kinetic": 0.5},
                     "foundations": {"groups": ["block0"], "anchor": "bottom"},
                     "pendulum": {"pivot": [-0.05, 0.01, 0.33], "length": 0.3, "bob_mass": 0.5, "angle": 20}},
     "simulation": {"dt": 2.0e-4, "duration": 0.002, "steps_per_launch": 3},
     "output": {"plots": False, "frames": False, "video": False}},
    # a short column of hexagonal blocks hanging from its ceiling, reinforced capital
    {"name": "fuzz_column",
     "scene": {"columns": [{"atom": {"type": "hex_autopiled", "mesh": 0.02, "mass": 0.01, "stiffness": 20000,
                                     "damping": 1.0}, "count": 2, "position": [0.0, 0.0, 0.02], "ceiling": True}]},
     "cement": {"stiffness": 10000, "damping": 0.5, "contact_distance": 0.021,
                "ceiling": {"stiffness": 20000, "peak_ratio": 1.1, "break_ratio": 1.3, "free_ratio": 1.35}},
     "environment": {"collisions": {"stiffness": 10000, "damping": 0.5}},
     "simulation": {"dt": 1.0e-4, "duration": 0.002, "steps_per_launch": 3},
     "output": {"plots": False}},
    # a tiny lego wall that settles before the cement sets
    {"name": "fuzz_wall",
     "scene": {"walls": [{"atom": {"type": "lego", "mesh": 0.02, "mass": 0.01, "stiffness": 20000, "damping": 1.0},
                          "rows": 1, "per_row": 2, "position": [0.0, 0.0, 0.0099]}]},
     "cement": {"contact_distance": 0.021},
     "environment": {"foundations": {"groups": ["wall0.row0.atom0"], "anchor": "bottom"}},
     "simulation": {"dt": 1.25e-4, "duration": 0.002, "settle_time": 0.001, "settle_damping": 0.5, "steps_per_launch": 3},
     "output": {"plots": False, "fps": 100}},
]
#: Keys the run fuzz leaves alone or only sets to safe values: they decide how many steps a run takes
#: (the validate fuzz covers them with every kind of value).
RUN_TIMING = {("simulation", "duration"), ("simulation", "settle_time"), ("simulation", "dt"), ("output", "fps"),
              ("simulation", "steps_per_launch"), ("simulation", "threads"), ("simulation", "arch")}


def value_for_run(old):
    """Mostly plausible edits of scalars (so that many mutated scenes really run), sometimes a weird
    value; sections are mostly left as they are. Numbers that size the scene stay small (_small_scene)."""
    if isinstance(old, dict) or (isinstance(old, list) and not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in old)):
        return st.one_of(st.just(old), st.just(old), st.just(old), weird)
    return st.one_of(plausible(old), plausible(old), plausible(old), plausible(old), weird)


def _small_scene(data):
    """Keep counts small: a mutation must not turn a run example into a long one."""
    scene = data.get("scene") if isinstance(data, dict) else None
    if not isinstance(scene, dict):
        return data
    for section, keys in (("blocks", ()), ("columns", ("count",)), ("walls", ("rows", "per_row")),
                          ("piles", ("count",))):
        items = scene.get(section)
        if isinstance(items, list):
            del items[3:]
            for it in items:
                if isinstance(it, dict):
                    for k in keys:
                        if isinstance(it.get(k), (int, float)) and not isinstance(it.get(k), bool) \
                                and math.isfinite(it[k]) and it[k] > 3:
                            it[k] = 3
                    atom = it.get("atom")
                    if isinstance(atom, dict) and isinstance(atom.get("n_masses"), (int, float)) \
                            and not isinstance(atom.get("n_masses"), bool) and atom["n_masses"] > 120:
                        atom["n_masses"] = 120
    return data


@settings(max_examples=24, **FUZZ)
@given(data=st.data())
def test_run_survives_mutated_small_configs(files, data):
    i = data.draw(st.integers(0, len(RUN_BASES) - 1), label="base")
    n_ops = data.draw(st.integers(0, 2), label="edits")
    mutated = _small_scene(mutate(RUN_BASES[i], data.draw, n_ops, value_for_run, protected=RUN_TIMING,
                                  edits=("replace", "replace", "replace", "drop", "list")))
    p = files.write(dump(mutated))
    timing = [f"simulation.duration={data.draw(st.sampled_from(['0.002', '0.001', '0']), label='duration')}",
              f"simulation.settle_time={data.draw(st.sampled_from(['0', '0.0005']), label='settle')}",
              f"simulation.dt={data.draw(st.sampled_from(['1.0e-4', '5.0e-5', '1.0e-4', '5.0e-2']), label='dt')}",
              f"output.fps={data.draw(st.sampled_from(['25', '500', '1e4']), label='fps')}"]
    argv = ["run", p, "--no-video", "--quiet", "--out", files.folder()] + [f"--set={s}" for s in timing]
    rc, out, err = call(argv, RUN_LIMIT)
    # exit 1: a run that failed (a blow-up); 2: bad input
    line = check_outcome(argv, p, rc, out, err, error_codes=(1, 2))
    event(f"exit {rc}" + (f": {line.split(': ')[3] if line.count(': ') > 3 else line}"[:60] if line else ""))


def test_run_fuzz_bases_run():
    """The run fuzz starts from scenes that run (so its examples are not all refused up front)."""
    from tcement.scenes import stability_bound

    for base in RUN_BASES:
        cfg = C.parse_config(copy.deepcopy(base), "<base>")
        assert cfg.simulation.dt <= stability_bound(cfg), base["name"]


# --------------------------------------------------------------------------- huge scenes are refused at once
HUGE = [
    ("scene: {walls: [{atom: {type: lego}, rows: 1000, per_row: 1000}]}\n", [], "scene.walls[0]"),
    ("scene: {piles: [{atom: {type: helix, n_masses: 400}, count: 10000}]}\n", [], "scene.piles[0]"),
    ("scene: {columns: [" + ", ".join(["{count: 1000}"] * 50) + "]}\n", [], "scene"),
    ("scene: {walls: [{atom: {type: lego}, rows: 200, per_row: 100}]}\n", [], "scene.walls[0]"),
    ("scene: {piles: [{atom: {type: cube}, count: 6000}, {atom: {type: cube}, count: 6000}]}\n", [], "scene"),
    ("scene: {blocks: [{atom: {type: helix, n_masses: 100000}}]}\n", [], "scene.blocks[0].atom.n_masses"),
    ("scene: {blocks: [{atom: {type: cube}}]}\n", ["output.resolution=[100000, 100000]"], "output.resolution"),
    ("scene: {blocks: [{atom: {type: cube}}]}\n", ["output.fps=1e6", "simulation.duration=100"], "output.fps"),
    ("scene: {blocks: [{atom: {type: cube}}]}\n", ["output.fps=1e4", "simulation.duration=1e5"],
     "simulation.duration"),
    ("scene: {blocks: [{atom: {type: cube}}]}\n", ["simulation.dt=1e-12"], "simulation.dt"),
    ("scene: {blocks: [{atom: {type: cube}}]}\n", ["simulation.dt=1e-300", "output.fps=1e-300"], "simulation.dt"),
    ("scene: {blocks: [{atom: {type: cube}}]}\n", ["simulation.dt=1e-9", "simulation.settle_time=1e4"],
     "simulation.dt"),
    ("scene: {blocks: [{atom: {type: cube}}]}\n", ["simulation.dt=1e-300", "output.fps=1e-300",
                                                  "simulation.duration=0"], "simulation.dt"),
    ("scene: {blocks: [{atom: {type: cube}}]}\n", ["simulation.steps_per_launch=999"], "simulation.steps_per_launch"),
]


@pytest.mark.parametrize("cmd", ["validate", "run"])
@pytest.mark.parametrize("text,sets,key", HUGE, ids=[h[2] + "-" + str(i) for i, h in enumerate(HUGE)])
def test_huge_scenes_and_runs_are_refused_at_once(files, cmd, text, sets, key):
    p = files.write(text)
    out_dir = files.folder()
    argv = [cmd, p] + [f"--set={s}" for s in sets] + (["--no-video", "--quiet", "--out", out_dir] if cmd == "run"
                                                     else [])
    t0 = time.perf_counter()
    rc, out, err = call(argv, 20.0)
    took = time.perf_counter() - t0
    line = check_outcome(argv, p, rc, out, err)
    assert line is not None, f"{argv}: accepted ({out.strip()})"
    # the key at fault: from the file (": key:") or from the command line ("--set key=value:")
    at = re.search(rf"(: {re.escape(key)}|--set {re.escape(key)}=[^:]*):", line)
    assert at, (key, line)
    assert any(ch.isdigit() for ch in line[at.end():]), ("the limit is not stated", line)
    assert took < 5.0, (argv, took)
    assert not out_dir.exists() or not any(out_dir.iterdir()), "a refused run wrote outputs"


def test_limits_name_the_allowed_maximum(files):
    p = files.write(HUGE[0][0])
    line = check_outcome(["validate", p], p, *call(["validate", p], 20.0))
    assert line is not None and f"{C.MAX_MASSES}" in line, line
    assert "53000000" in line, line  # the estimate: 1000 x 1000 bricks of 53 masses
    p = files.write(HUGE[0][0].replace("rows: 1000, per_row: 1000", "rows: 200, per_row: 100"))
    line = check_outcome(["validate", p], p, *call(["validate", p], 20.0))
    assert line is not None and f"{C.MAX_ATOMS} atoms" in line and "20000 atoms" in line, line
    p = files.write(HUGE[0][0].replace("rows: 1000, per_row: 1000", "rows: 2, per_row: 3"))
    rc, out, err = call(["validate", p, "--set=simulation.dt=5e-5"], 20.0)
    assert rc == 0, err  # a small wall is fine


def test_foundation_anchors_come_from_each_atoms_own_kind(files):
    """Two helices of different lengths: the 'end' anchor of each is its own last three masses
    (it was looked up by atom type, so the shorter helix got the longer one's indices)."""
    from tcement import scenes as S

    cfg = C.parse_config({"scene": {"blocks": [
        {"atom": {"type": "helix", "n_masses": 30}, "position": [0.0, 0.0, 0.1]},
        {"atom": {"type": "helix", "n_masses": 20}, "position": [0.5, 0.0, 0.1], "group": "short"}]},
        "environment": {"foundations": {"groups": ["block0", "short"], "anchor": "end"}}}, "<two helices>")
    b, info = S.populate(cfg)
    want = [int(b.atom_masses(0)[k]) for k in (27, 28, 29)] + [int(b.atom_masses(1)[k]) for k in (17, 18, 19)]
    assert sorted(info.foundation_masses.tolist()) == sorted(want)


def test_atoms_on_top_of_each_other_are_refused_with_the_key(files):
    """A duplicated block (same place): refused by name, not by the builder's zero-length cement link."""
    p = files.write(SMALL)
    argv = ["validate", p, "--set=scene.blocks.1.position=[0.0, 0.0, 0.05]"]
    line = check_outcome(argv, p, *call(argv, VALIDATE_LIMIT))
    assert line is not None and ": scene.blocks[1]:" in line and "scene.blocks[0]" in line, line
    assert "[from --set]" in line, line
