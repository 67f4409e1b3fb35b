"""``tcement sweep``: its options and what the command does with them.

Exit codes: 0 every cell ok; 1 the sweep finished but some cell failed, timed out or was lost
(see results.csv); 2 bad input (nothing written); 130 interrupted (finished cells stay).
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from .spec import CELL_CAP

__all__ = ["add_parser", "cmd_sweep"]


def add_parser(sub, add_set) -> None:
    s = sub.add_parser(
        "sweep", help="run a config over many parameter values on Dask (phase diagram, contact sheet)",
        description="Run CONFIG once per cell: the Cartesian product of the --vary lists (or --zip, or --samples "
                    "random points), or the cells of a SWEEP.yaml. Cells run in parallel on a local Dask cluster "
                    "(one single-threaded worker per core, listening on 127.0.0.1 only) or on --scheduler "
                    "(tls:// with --tls-ca-file, --tls-cert, --tls-key). Writes cells/<id>/, results.csv, "
                    "results.parquet, sweep.resolved.yaml, phase.png and contact_sheet.png into "
                    "renders/sweeps/<name>/ or --out DIR; running the same sweep again resumes it.")
    s.add_argument("config", metavar="CONFIG", help="a YAML config, or a SWEEP.yaml (base:, vary:, mode:, ...)")
    s.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...|KEY=LO:HI:N[:log]",
                   help="a varied key (those of --set) and its values; repeatable")
    add_set(s)
    s.add_argument("--zip", action="store_true", help="pair the --vary lists (same lengths) instead of crossing them")
    s.add_argument("--samples", type=int, metavar="N", help="N random points in the ranges (and lists)")
    s.add_argument("--seed", type=int, default=None, metavar="S", help="seed of --samples (default 0)")
    s.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: one per core)")
    s.add_argument("--scheduler", metavar="tls://HOST:8786", help="use this running Dask scheduler (default: "
                                                                   "$DASK_SCHEDULER_ADDRESS, else a local cluster "
                                                                   "listening on 127.0.0.1 only)")
    s.add_argument("--tls-ca-file", metavar="CA", help="with a tls:// --scheduler: the cluster's CA certificate "
                                                       "(PEM), which signed the scheduler's certificate")
    s.add_argument("--tls-cert", metavar="CERT", help="with a tls:// --scheduler: this client's certificate (PEM), "
                                                      "signed by the same CA")
    s.add_argument("--tls-key", metavar="KEY", help="with a tls:// --scheduler: the private key of --tls-cert (PEM, "
                                                    "unencrypted)")
    dash = s.add_mutually_exclusive_group()
    dash.add_argument("--dashboard", metavar="ADDRESS", help="local cluster: where its Dask dashboard listens "
                                                             "(default 127.0.0.1:8787; PORT or :PORT stay on "
                                                             "127.0.0.1, 0 any free port)")
    dash.add_argument("--no-dashboard", action="store_true", help="local cluster: no dashboard")
    s.add_argument("--cell-timeout", type=float, metavar="S", help="stop a cell after S seconds (status timeout)")
    s.add_argument("--retry-failed", action="store_true", help="rerun the cells that failed, timed out or were lost")
    s.add_argument("--out", metavar="DIR", help="sweep folder (default renders/sweeps/<name>/)")
    s.add_argument("--yes", action="store_true", help=f"run more than {CELL_CAP} cells")
    s.add_argument("--quiet", action="store_true", help="no progress bar")


def cmd_sweep(ns) -> int:
    from . import _is_sweep_file
    from .cluster import DEFAULT_DASHBOARD
    from .engine import run_sweep
    from .spec import SweepError, build_spec, load_sweep_file, parse_vary

    p = Path(ns.config)
    if not p.exists():
        raise SweepError(f"{ns.config}: no such file")
    mode = "random" if ns.samples is not None else ("zip" if ns.zip else "grid")
    if ns.zip and ns.samples is not None:
        raise SweepError("--zip and --samples cannot be given together")
    if ns.seed is not None and ns.samples is None:
        raise SweepError("--seed is the seed of --samples; give --samples N with it")
    if p.is_file() and _is_sweep_file(p):
        if ns.vary or ns.zip or ns.samples is not None:
            raise SweepError(f"{ns.config}: a sweep file says what varies; --vary, --zip and --samples go with a "
                             "config file")
        kw = load_sweep_file(p)
        kw["fixed"] = list(kw["fixed"]) + list(ns.overrides)
    else:
        if not ns.vary:
            raise SweepError(f"{ns.config}: nothing to vary: give --vary KEY=V1,V2,... or KEY=LO:HI:N[:log]")
        kw = {"base": ns.config, "axes": [parse_vary(v) for v in ns.vary], "mode": mode,
              "fixed": list(ns.overrides), "samples": ns.samples, "seed": ns.seed or 0, "source": ns.config}
    spec = build_spec(confirm=ns.yes, **kw)
    hint = "run `" + " ".join(["tcement", *map(shlex.quote, sys.argv[1:])]) + "` again" if sys.argv[1:2] == ["sweep"] \
        else "run the same command again"
    dashboard = None if ns.no_dashboard else (DEFAULT_DASHBOARD if ns.dashboard is None else ns.dashboard)
    df = run_sweep(spec, out=ns.out, workers=ns.workers, scheduler=ns.scheduler, cell_timeout=ns.cell_timeout,
                   retry_failed=ns.retry_failed, progress=False if ns.quiet else None, resume_hint=hint,
                   dashboard=dashboard, tls=(ns.tls_ca_file, ns.tls_cert, ns.tls_key), cli=True)
    return 0 if len(df) and (df["status"] == "ok").all() else 1
