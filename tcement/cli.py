"""``tcement`` command line: ``validate``, ``run``, ``view``, ``atoms``, ``bench``, ``sweep``, ``export``.

Exit codes: 0 success; 2 bad input (config, options, existing output folder, missing file);
1 a run that failed (blow-up, engine error); 130 interrupted. Errors are one line on stderr,
never a traceback (set ``TCEMENT_DEBUG=1`` to see one for an internal error).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 1


def _err(msg: str) -> None:
    line = " ".join(str(msg).split())
    print(f"tcement: error: {line}", file=sys.stderr, flush=True)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's default prints usage too)
        _err(f"{self.prog}: {message} (see {self.prog} --help)")
        raise SystemExit(EXIT_BAD_INPUT)


def _add_set(p):
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a config value (YAML scalar or flow list), e.g. --set simulation.duration=0.5; "
                        "repeatable")


#: The commands whose parsers are built without the sweep's (importing tcement.sweep loads Dask's
#: configuration: a quarter of a second a ``tcement run`` does not need).
_NOT_SWEEP = ("validate", "run", "atoms", "export", "bench")


def build_parser(with_sweep: bool = True) -> argparse.ArgumentParser:
    p = _Parser(prog="tcement", description="Physical construction and fracture of mass-spring objects "
                                            "(Luciani & Godard 1997) on Taichi.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"tcement {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="also show Taichi's version banner (on stderr)")
    sub = p.add_subparsers(dest="cmd", metavar="COMMAND", parser_class=_Parser)
    v = sub.add_parser("validate", help="check a config (schema, groups, time-step stability) without running",
                       description="Validate CONFIG: the schema, the scene it builds and the stability bound of "
                                   "its time step. Compiles nothing.")
    v.add_argument("config", metavar="CONFIG", help="YAML config file")
    _add_set(v)
    r = sub.add_parser("run", help="run a config headless and write its outputs",
                       description="Run CONFIG and write metrics.csv, breaks.csv, summary.json, "
                                   "config.resolved.yaml (and frames/, <name>.mp4, plots/ when available) "
                                   "into renders/<name>/ or --out DIR.")
    r.add_argument("config", metavar="CONFIG", nargs="?", help="YAML config file (optional with --resume)")
    r.add_argument("--out", metavar="DIR", help="output folder (default renders/<config name>/)")
    r.add_argument("--resume", metavar="DIR", help="continue the stopped or killed run in DIR from its last "
                                                  "checkpoint, with its config and options; the outputs are "
                                                  "those of an uninterrupted run")
    r.add_argument("--checkpoint-every", type=int, metavar="N", help="save the run state every N frames "
                                                                     "(default output.checkpoint_every; 0: never)")
    _add_set(r)
    r.add_argument("--force", action="store_true", help="overwrite an existing, non-empty output folder")
    r.add_argument("--no-video", action="store_true", help="no rendering at all (metrics only)")
    r.add_argument("--frames-only", action="store_true", help="PNG frames but no MP4")
    r.add_argument("--frame", type=float, metavar="T", help="stop at T s after the release and write one still PNG")
    r.add_argument("--arch", choices=("cpu", "vulkan", "cuda"), help="Taichi backend (default: simulation.arch)")
    r.add_argument("--quiet", action="store_true", help="no progress bar and no summary line")
    r.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                   help="also show Taichi's version banner (on stderr)")
    r.add_argument("--trajectory", action="store_true", default=None,
                   help="also write trajectory.h5, every frame (output.trajectory: true)")
    from .config.schema import COLOR_MODES

    r.add_argument("--color-by", choices=COLOR_MODES, metavar="MODE",
                   help=f"colour the masses by {', '.join(COLOR_MODES)} (output.color_by; default fragment in the "
                        "solid style, atom in lines)")
    a = sub.add_parser("atoms", help="print the atom catalogue (masses, links, lengths)",
                       description="The atoms of tcement.atoms: masses, links, distinct rest lengths.")
    a.add_argument("--json", action="store_true", help="JSON instead of a table")
    e = sub.add_parser("export", help="export a run's trajectory.h5 to USD, VTK, extended XYZ or OBJ",
                       description="Export the trajectory.h5 of RUN_DIR (a run made with --trajectory) to USD "
                                   "(Blender, Houdini), VTK (.vtp series + .pvd, ParaView), extended XYZ (OVITO, "
                                   "ASE) or one frame's fragments as OBJ + MTL (Blender, MeshLab), by default into "
                                   "RUN_DIR/export/. usd and vtk need the 'export' extra.")
    e.add_argument("run_dir", metavar="RUN_DIR", help="a run's output folder holding trajectory.h5")
    e.add_argument("--to", required=True, choices=("usd", "vtk", "xyz", "obj"), help="output format")
    e.add_argument("--out", metavar="PATH", help="output file (usd, xyz, obj) or folder (vtk); default "
                                                 "RUN_DIR/export/<name>.usd, <name>_vtk/, <name>.xyz, "
                                                 "<name>_<frame>.obj")
    e.add_argument("--frames", metavar="A:B:S", help="frames A, A+S, ... before B (B excluded, each part optional; "
                                                     "default every frame)")
    e.add_argument("--frame", type=float, metavar="T", help="obj: the frame nearest T s after the release "
                                                            "(default the last)")
    e.add_argument("--force", action="store_true", help="replace an existing output")
    e.add_argument("--points", action="store_true", help="usd: masses as Points with widths instead of one "
                                                         "mesh per atom")
    from .view.command import add_parser as _add_view

    _add_view(sub, _add_set)
    if with_sweep:
        from .sweep.command import add_parser as _add_sweep

        _add_sweep(sub, _add_set)
    b = sub.add_parser("bench", help="benchmarks (tcement.bench); arguments are passed on", add_help=False)
    b.add_argument("args", nargs=argparse.REMAINDER)
    return p


def cmd_validate(ns) -> int:
    from .config import load_config
    from .scenes import populate, stability_bound

    cfg = load_config(ns.config, ns.overrides)
    b, info = populate(cfg)
    bound = stability_bound(cfg)
    if cfg.simulation.dt > bound and not cfg.simulation.check_stability:
        print(f"{ns.config}: warning: dt {cfg.simulation.dt:g} s is over the stability bound {bound:.4g} s and "
              f"simulation.check_stability is false: expect a blow-up", file=sys.stderr)
    elif cfg.simulation.dt > bound:
        from .config import config_error

        raise config_error(cfg, "simulation.dt", f"{cfg.simulation.dt:g} s is over the stability bound "
                                                 f"{bound:.4g} s of this scene; use dt <= {bound:.4g}")
    n_atoms = len(info.groups.get("all", []))
    print(f"{ns.config}: ok: {cfg.name}: {n_atoms} atoms, {b.mass_count} masses, {b.link_count} atom links; "
          f"dt {cfg.simulation.dt:g} s <= bound {bound:.4g} s; {cfg.simulation.duration:g} s at "
          f"{cfg.output.fps:g} fps")
    return 0


def _install_sigterm() -> None:
    """SIGTERM stops a run like Ctrl-C: outputs closed cleanly, the checkpoint kept."""
    import signal

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (tests calling main() from a thread)
        pass


def cmd_run(ns) -> int:
    from .config import load_config
    from .run import resume, run

    _install_sigterm()
    if ns.resume is not None:
        clash = [opt for opt, v in (("--out", ns.out), ("--set", ns.overrides), ("--force", ns.force),
                                    ("--no-video", ns.no_video), ("--frames-only", ns.frames_only),
                                    ("--frame", ns.frame is not None), ("--arch", ns.arch),
                                    ("--checkpoint-every", ns.checkpoint_every is not None),
                                    ("--trajectory", ns.trajectory), ("--color-by", ns.color_by)) if v]
        if clash:
            raise _UsageError(f"run --resume continues a run with the options it was started with; "
                              f"{', '.join(clash)} cannot be given with it")
        cfg = load_config(ns.config) if ns.config else None
        summary = resume(ns.resume, progress=False if ns.quiet else None, cfg=cfg, background_plots=True)
        _print_summary(ns, summary)
        return 0
    if ns.config is None:
        raise _UsageError("run needs a CONFIG (or --resume DIR)")
    if ns.checkpoint_every is not None and ns.checkpoint_every < 0:
        raise _UsageError(f"--checkpoint-every must be a number of frames >= 0, got {ns.checkpoint_every}")
    overrides = (list(ns.overrides) + (["output.trajectory=true"] if ns.trajectory else [])
                 + ([f"output.color_by={ns.color_by}"] if ns.color_by else []))
    cfg = load_config(ns.config, overrides)  # as config values: config.resolved.yaml says so
    render = not ns.no_video
    frames = None
    video = None
    if ns.frames_only:
        frames, video = True, False
    progress = False if ns.quiet else None
    summary = run(cfg, out_dir=ns.out, force=ns.force, render=render, frames=frames, video=video,
                  still_at=ns.frame, arch=ns.arch, progress=progress, checkpoint_every=ns.checkpoint_every,
                  background_plots=True)
    _print_summary(ns, summary)
    return 0


def _count(n: int, what: str) -> str:
    """``1 fragment``, ``3 fragments``."""
    return f"{n} {what}" + ("" if n == 1 else "s")


def summary_line(summary: dict) -> str:
    """The one line ``tcement run`` prints: the steps of this run, the time spent stepping and its
    rate apart from the time in all (build, measures, frames, outputs), and what broke."""
    st = summary.get("stepping") or {}
    steps = int(st.get("steps", summary.get("steps_after_release", 0)))
    rate = st.get("steps_per_s")
    mode = (summary.get("execution") or {}).get("mode", "?")
    return (f"{summary['name']}: {_count(summary['frames'], 'frame')}, {_count(steps, 'step')}, "
            f"{float(st.get('time_s', 0.0)):.1f} s stepping ({(rate or 0):,.0f} steps/s, {mode}), "
            f"{summary['wall_time_s']:.1f} s in all; {_count(summary['broken_links'], 'broken cement link')}, "
            f"{_count(summary['fragments_final'], 'fragment')}; {_slow_motion(summary)}outputs in {summary['out_dir']}")


def _slow_motion(summary: dict) -> str:
    """``video 4x slower (100 fps played at 25); `` when the video plays slower (or faster) than
    it was sampled, else nothing."""
    f = summary.get("slow_motion")
    if f is None or f == 1.0:
        return ""
    fps, play = summary.get("fps"), summary.get("playback_fps")
    rates = f" ({fps:g} fps played at {play:g})" if fps and play else ""
    return f"video {f:g}x slower{rates}; " if f > 1 else f"video {1 / f:g}x faster{rates}; "


def _print_summary(ns, summary) -> None:
    if not ns.quiet:
        print(summary_line(summary))


class _UsageError(ValueError):
    """Options that do not go together."""


def cmd_atoms(ns) -> int:
    from . import atoms

    if ns.json:
        print(json.dumps(atoms.table(), indent=2))
    else:
        print(atoms.format_counts())
    return 0


def cmd_sweep(ns) -> int:
    from .sweep.command import cmd_sweep as run_sweep_command

    return run_sweep_command(ns)


def cmd_view(ns) -> int:
    from .view.command import cmd_view as run_view_command

    return run_view_command(ns, _err)


def cmd_export(ns) -> int:
    from .export import export

    path = export(ns.run_dir, ns.to, out=ns.out, frames=ns.frames, force=ns.force, points=ns.points,
                  frame=ns.frame)
    print(f"{ns.to}: {path}")
    return 0


def cmd_bench(ns) -> int:
    from . import bench

    return int(bench.main(list(ns.args)) or 0)


def _taichi_messages(verbose: bool, simulates: bool) -> None:
    """Keep Taichi off stdout, which carries only tcement's own output (JSON, tables, summaries).

    Taichi prints a version banner on stdout when it is imported: switched off here
    (``ENABLE_TAICHI_HEADER_PRINT``, honoured by Taichi and inherited by subprocesses); with
    ``--verbose`` the commands that simulate print it on stderr. Taichi's ``ti.init`` line goes to
    stderr (tcement.runtime); its C++ log writes to stderr already."""
    os.environ["ENABLE_TAICHI_HEADER_PRINT"] = "0"
    if verbose and simulates:
        import contextlib

        import taichi._lib.utils as ti_utils  # (not under a redirected stdout: Taichi would then buffer prints)

        header = getattr(ti_utils, "_print_taichi_header", None)
        if header is not None:
            with contextlib.redirect_stdout(sys.stderr):
                header()


def _one_line_deprecations() -> None:
    """Show tcement's deprecation notes as one line on stderr (Python's default adds the source
    line of the warning call, which means nothing to a user of the CLI)."""
    import warnings

    from .launch import TcementDeprecationWarning

    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, TcementDeprecationWarning):
            print(f"tcement: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show


def main(argv=None) -> int:
    # numpy's BLAS works only on the scenes' small matrices (an atom's prestress, a rigid fit):
    # its worker threads would only start, spin and fight the simulation for the cores
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    argv = sys.argv[1:] if argv is None else list(argv)
    first = next((i for i, a in enumerate(argv) if a not in ("-v", "--verbose")), len(argv))
    parser = build_parser(with_sweep=not (first < len(argv) and argv[first] in _NOT_SWEEP))
    if first < len(argv) and argv[first] == "bench":  # everything after it is tcement.bench's (argparse's
        # REMAINDER would refuse a leading option such as `tcement bench --quick` or `tcement bench -h`)
        ns = argparse.Namespace(cmd="bench", args=argv[first + 1:], verbose=first > 0)
    else:
        try:
            ns = parser.parse_args(argv)
        except SystemExit as e:
            return int(e.code or 0)
    if ns.cmd is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    debug = os.environ.get("TCEMENT_DEBUG", "") not in ("", "0")
    _one_line_deprecations()
    _taichi_messages(ns.verbose, simulates=ns.cmd in ("run", "bench", "view"))
    import yaml

    from .config import ConfigError

    try:
        return {"validate": cmd_validate, "run": cmd_run, "view": cmd_view, "atoms": cmd_atoms, "bench": cmd_bench,
                "sweep": cmd_sweep, "export": cmd_export}[ns.cmd](ns)
    except KeyboardInterrupt as e:  # RunInterrupted says where the checkpoint is
        _err(str(e) or "interrupted")
        return 130
    except (ConfigError, FileExistsError, FileNotFoundError, IsADirectoryError, yaml.YAMLError) as e:
        if debug:
            raise
        _err(e)
        return EXIT_BAD_INPUT
    except ValueError as e:  # engine checks (UnstableTimeStep, bad values the schema cannot see)
        if debug:
            raise
        _err(e)
        return EXIT_BAD_INPUT
    except RuntimeError as e:  # SimulationBlowUp, backend problems
        if debug:
            raise
        _err(e)
        return EXIT_RUN_FAILED
    except Exception as e:  # an internal error: still one line (TCEMENT_DEBUG=1 for the traceback)
        if debug:
            raise
        _err(f"internal error: {type(e).__name__}: {e} (set TCEMENT_DEBUG=1 for the traceback)")
        return EXIT_RUN_FAILED


def entry() -> None:
    """The ``tcement`` console script: :func:`main`, then, for the commands that allow it, the
    quick exit of :mod:`tcement.quick_exit` (the interpreter's shutdown skipped)."""
    from . import quick_exit

    argv = sys.argv[1:]
    code = main(argv)
    if quick_exit.wanted(argv):
        quick_exit.leave(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
