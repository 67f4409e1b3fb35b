"""The Dask cluster a sweep runs on: a local one that listens on loopback only, or a running one.

Local (the default): a ``LocalCluster`` of single-threaded worker processes whose scheduler,
nannies, workers and dashboard all listen on 127.0.0.1, so nothing of the sweep is reachable
from the network (other users of this machine can still reach loopback: give ``security=`` a
``distributed.Security.temporary()`` from Python to make the local cluster use TLS as well).
Dask's own default would put the dashboard on every interface.

Remote: ``scheduler="tls://HOST:PORT"`` (or ``DASK_SCHEDULER_ADDRESS``) with a client certificate
(tcement.sweep.tls). A ``tcp://`` scheduler outside this machine still works, with a warning.
"""

from __future__ import annotations

import logging
import os
import warnings

from .spec import SweepError
from .tls import (client_security, explain_tls_failure, is_loopback_host, plain_tcp_warning, scheme_host_port,
                  tls_options_security)

__all__ = ["open_client", "n_workers", "dashboard_text", "dashboard_address", "CONNECT_TIMEOUT_S",
           "DEFAULT_DASHBOARD", "LOOPBACK"]

#: How long to wait for a scheduler given by address before calling it unreachable (s).
CONNECT_TIMEOUT_S = 10.0
LOOPBACK = "127.0.0.1"
#: Where the local cluster's dashboard listens (Dask's default port, on loopback).
DEFAULT_DASHBOARD = f"{LOOPBACK}:8787"


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def dashboard_address(value) -> str | None:
    """The dashboard's listening address from ``--dashboard``: ``PORT`` or ``:PORT`` stay on
    loopback (Dask would take ``:PORT`` as every interface), ``HOST:PORT`` as given; None or False: off."""
    if value is None or value is False:
        return None
    if value is True:
        return DEFAULT_DASHBOARD
    text = str(value).strip()
    if "://" in text:
        text = text.split("://", 1)[1]
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = "", text
    if ":" in host or host.startswith("["):
        raise SweepError(f"--dashboard {value}: Dask's dashboard takes an IPv4 address or a host name, not IPv6; "
                         f"use {LOOPBACK}:PORT")
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise SweepError(f"--dashboard {value}: give PORT, :PORT (both on {LOOPBACK}) or HOST:PORT, with PORT a number "
                         "from 0 (any free port) to 65535")
    return f"{host or LOOPBACK}:{port}"


def open_client(workers: int | None = None, scheduler: str | None = None, security=None,
                dashboard=DEFAULT_DASHBOARD, tls=None, log=None, cli: bool = False):
    """(client, cluster or None).

    ``scheduler`` (or DASK_SCHEDULER_ADDRESS): connect to it, with ``security`` (a
    ``distributed.Security``) or ``tls`` (the CLI's ``(ca_file, cert, key)``), else Dask's config.
    Otherwise start a LocalCluster on loopback of ``workers`` single-threaded processes (default:
    one per core), its dashboard on ``dashboard`` (None: off). Raises SweepError (one line) for
    bad options or certificates and when the scheduler cannot be reached or refuses us."""
    if log is None:
        def log(msg):
            pass
    from_env = not scheduler and bool(os.environ.get("DASK_SCHEDULER_ADDRESS"))
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    tls_given = tls is not None and any(v is not None for v in tls)
    if tls_given and security is not None:
        raise SweepError("give either security= or the --tls-* options, not both")
    if tls_given:
        security = tls_options_security(*tls)
    if address:
        label = "DASK_SCHEDULER_ADDRESS" if from_env else ("--scheduler" if cli else "scheduler")
        return _connect(address, label, workers, security, dashboard, log, cli), None
    if tls_given:
        raise SweepError("--tls-ca-file, --tls-cert and --tls-key are the certificates for a tls:// --scheduler; "
                         "the local cluster listens on loopback only and needs none")
    return _local(workers, security, dashboard, log)


def _connect(address, label, workers, security, dashboard, log, cli):
    from distributed import Client

    if workers is not None:
        raise SweepError(f"--workers starts a local cluster; it cannot be given with {label} "
                         "(start workers on the cluster with `dask worker ADDRESS --nthreads 1`)")
    if dashboard != DEFAULT_DASHBOARD:
        raise SweepError(f"--dashboard and --no-dashboard set the local cluster's dashboard; with {label} the "
                         "dashboard is the scheduler's (`dask scheduler --dashboard-address ...`)")
    scheme, _, _ = scheme_host_port(address)
    security = client_security(address, label, security, cli=cli)
    warning = plain_tcp_warning(address, label)
    if warning:
        log(warning)
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S, security=security)
    except Exception as e:  # OSError, TimeoutError, ValueError for a bad address, CommClosedError (TLS)
        reason = explain_tls_failure(address, security, label, cli=cli) if scheme == "tls" else None
        if reason:
            raise SweepError(reason) from None
        why = " ".join(str(e).split())[:200] or type(e).__name__
        raise SweepError(f"{label} {address}: cannot reach the Dask scheduler ({why})") from None


def _local(workers, security, dashboard, log):
    import dask
    from distributed import Client, LocalCluster

    n = _cores() if workers is None else int(workers)
    if n < 1:
        raise SweepError(f"--workers must be >= 1, got {workers}")
    dash = dashboard_address(dashboard)
    env = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    kw, cfg = {}, {}
    if dash is None:  # Dask's scheduler opens its HTTP server anyway (on 8787): on any free port, serving nothing
        kw["scheduler_kwargs"] = {"dashboard": False, "dashboard_address": f"{LOOPBACK}:0"}
        cfg["distributed.scheduler.http.routes"] = []
    if security is not None and not (security.tls_scheduler_cert and security.tls_worker_cert):
        raise SweepError("security= for the local cluster must hold its scheduler's and workers' certificates too "
                         "(distributed.Security.temporary() makes them); a client's certificate goes with scheduler=")
    if security is not None:
        kw["security"] = security
        kw["protocol"] = "tls://" if security.require_encryption else None
    with warnings.catch_warnings(), dask.config.set(cfg):  # "port 8787 is in use, using another": it is printed
        warnings.simplefilter("ignore")
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host=LOOPBACK,
                               dashboard_address=dash, worker_dashboard_address=None, silence_logs=logging.ERROR,
                               env=env, **kw)
    try:
        client = Client(cluster, security=security) if security is not None else Client(cluster)
    except BaseException:
        cluster.close()
        raise
    if dash is not None:
        _, host, _ = scheme_host_port(dash)
        if not is_loopback_host(host):
            try:
                dash = f"{host}:{cluster.scheduler.http_server.port}"
            except AttributeError:
                pass
            log(f"tcement: warning: the dashboard listens on {dash}, reachable from the network (it shows the sweep's "
                f"tasks and logs); --dashboard {LOOPBACK}:PORT keeps it on this machine")
    return client, cluster


def n_workers(client) -> int:
    try:
        return len(client.scheduler_info(n_workers=-1)["workers"])
    except TypeError:  # older distributed: no n_workers argument
        return len(client.scheduler_info()["workers"])


def dashboard_text(client, off: bool = False) -> str:
    """Where the dashboard is, for the sweep's first line (``off``: the local one was not started)."""
    if off:
        return "off"
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return "off (pip install bokeh to see it)"
    try:
        return client.dashboard_link
    except Exception:
        return "unknown"
