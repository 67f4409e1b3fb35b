"""Who can reach a sweep: the local cluster on loopback only, TLS to a running scheduler, refusals.

A TLS ``dask scheduler`` and ``dask worker`` are started here with the README's openssl recipe
for the CA and the scheduler's and worker's certificate, and ``python -m tcement.sweep.certs``
for the client's certificate (signed by that CA) and for another CA. One tiny cell (two cemented
cubes, 0.1 s) runs through it and through a local sweep, whose listening sockets are read while
it runs."""

import datetime
import json
import os
import re
import shutil
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import psutil
import pytest

import tcement
from tcement.cli import main
from tcement.sweep.certs import make_certs
from tcement.sweep.cluster import dashboard_address, dashboard_text, open_client
from tcement.sweep.tls import is_loopback_host, plain_tcp_warning
from test_sweep import ROOT, TINY

SWEEP = "base: tiny.yaml\nname: tiny_tls\nvary:\n  cement.stiffness: [900]\noutputs: {still: false}\n"


def _env():
    return dict(os.environ, OPENBLAS_NUM_THREADS="1",
                PYTHONPATH=os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))


def _readme_openssl_recipe() -> str:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```sh\n(.*?)```", text, flags=re.S)
    found = [b for b in blocks if "openssl req -x509" in b]
    assert len(found) == 1, "the README's openssl recipe is one sh block"
    return "\n".join(line.strip() for line in found[0].splitlines())


def _tls_args(ca, cert, key):
    return ["--tls-ca-file", str(ca), "--tls-cert", str(cert), "--tls-key", str(key)]


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    (d / "tiny.yaml").write_text(TINY)
    (d / "s.yaml").write_text(SWEEP)
    return d


@pytest.fixture(scope="module")
def tls_cluster(tmp_path_factory):
    assert shutil.which("openssl"), "the openssl command is needed (make test installs it)"
    d = tmp_path_factory.mktemp("tls")
    subprocess.run(["bash", "-e", "-c", _readme_openssl_recipe()], cwd=d, check=True, capture_output=True,
                   timeout=60)
    certs = d / "certs"
    make_certs(certs, ["client"])  # the script reuses the openssl CA found there
    other = make_certs(d / "other")  # a CA of its own
    server = _tls_args(certs / "ca.pem", certs / "dask.pem", certs / "dask.key")
    sfile = d / "scheduler.json"
    log = open(d / "cluster.log", "w")
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--protocol", "tls",
                               "--host", "127.0.0.1", "--port", "0", "--dashboard-address", "127.0.0.1:0",
                               "--scheduler-file", str(sfile), *server], stdout=log, stderr=log, env=_env())]
    try:
        deadline = time.time() + 120
        while not sfile.is_file() and time.time() < deadline and procs[0].poll() is None:
            time.sleep(0.2)
        assert sfile.is_file(), (d / "cluster.log").read_text()
        time.sleep(0.2)
        address = json.loads(sfile.read_text())["address"]
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file",
                                       str(sfile), *server, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                       "--host", "127.0.0.1"], stdout=log, stderr=log, env=_env()))
        from distributed import Client, Security

        sec = Security(tls_ca_file=str(certs / "ca.pem"), tls_client_cert=str(certs / "client.pem"),
                       tls_client_key=str(certs / "client.key"), require_encryption=True)
        with Client(address, security=sec, timeout=60) as c:
            c.wait_for_workers(1, timeout=120)
            workers = list(c.scheduler_info()["workers"])
        yield SimpleNamespace(address=address, ca=certs / "ca.pem", cert=certs / "client.pem",
                              key=certs / "client.key", security=sec, workers=workers, dir=d,
                              other_ca=other["ca"], other_cert=other["certs"]["dask"][0],
                              other_key=other["certs"]["dask"][1])
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


def _listening(pid: int) -> dict:
    """{(ip, port): pid} of the TCP sockets listening in process ``pid`` and its descendants."""
    out = {}
    try:
        root = psutil.Process(pid)
        procs = [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return out
    for p in procs:
        try:
            for s in p.net_connections(kind="inet"):
                if s.status == psutil.CONN_LISTEN:
                    out[(s.laddr.ip, s.laddr.port)] = p.pid
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return out


@pytest.fixture(scope="module")
def local_sweep(sweep_dir):
    """`tcement sweep s.yaml --workers 1` (default dashboard) in a process whose sockets are read as it runs."""
    out = sweep_dir / "local"
    p = subprocess.Popen([sys.executable, "-m", "tcement.cli", "sweep", str(sweep_dir / "s.yaml"), "--workers", "1",
                          "--out", str(out), "--quiet"], cwd=sweep_dir, env=_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    seen = {}
    deadline = time.time() + 300
    while p.poll() is None and time.time() < deadline:
        seen.update(_listening(p.pid))
        time.sleep(0.05)
    if p.poll() is None:
        p.kill()
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == 0, stderr
    return SimpleNamespace(out=out, sockets=seen, stderr=stderr, pid=p.pid)


def test_every_socket_of_a_local_sweep_listens_on_loopback(local_sweep):
    sockets, err = local_sweep.sockets, local_sweep.stderr
    sched = re.search(r"scheduler tcp://127\.0\.0\.1:(\d+)", err)
    dash = re.search(r"dashboard: http://127\.0\.0\.1:(\d+)/status", err)
    assert sched and dash, err
    ports = {port for _, port in sockets}
    assert int(sched.group(1)) in ports and int(dash.group(1)) in ports, (sockets, err)
    assert any(pid != local_sweep.pid for pid in sockets.values()), sockets  # the worker process's own
    assert len(sockets) >= 4, sockets  # scheduler, dashboard, nanny, worker
    assert all(is_loopback_host(ip) for ip, _ in sockets), sockets


def test_a_sweep_through_a_tls_scheduler_gives_the_cells_of_a_local_one(tls_cluster, local_sweep, sweep_dir,
                                                                         capsys, monkeypatch):
    monkeypatch.chdir(sweep_dir)
    assert all(w.startswith("tls://") for w in tls_cluster.workers), tls_cluster.workers
    out = sweep_dir / "tls"
    tls = _tls_args(tls_cluster.ca, tls_cluster.cert, tls_cluster.key)
    rc = main(["sweep", "s.yaml", "--scheduler", tls_cluster.address, *tls, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "skipped" not in err, err  # (contact_sheet.png with no stills: none, and no error)
    assert f"1 to run on 1 workers (scheduler {tls_cluster.address})" in err, err
    df = pd.read_csv(out / "results.csv")
    local = pd.read_csv(local_sweep.out / "results.csv")
    assert df["status"].tolist() == ["ok"] and df["worker"][0] in tls_cluster.workers
    assert df["cell"].tolist() == local["cell"].tolist()
    cell = df["cell"][0]
    with np.load(out / "cells" / cell / "state_final.npz") as a, \
            np.load(local_sweep.out / "cells" / cell / "state_final.npz") as b:
        assert sorted(a.files) == sorted(b.files) and a.files
        for k in a.files:
            assert np.array_equal(a[k], b[k]), k
    for name in ("breaks.csv", "metrics.csv"):
        assert (out / "cells" / cell / name).read_bytes() == (local_sweep.out / "cells" / cell / name).read_bytes()
    # from Python with security=, and with Dask's own config keys: both connect (the cell is done: resumed)
    msgs = []
    tcement.sweep("s.yaml", scheduler=tls_cluster.address, security=tls_cluster.security, out=out,
                  log=msgs.append)
    assert "1 done before, 0 to run on 1 workers" in msgs[0], msgs
    import dask

    msgs.clear()
    with dask.config.set({"distributed.comm.tls.ca-file": str(tls_cluster.ca),
                          "distributed.comm.tls.client.cert": str(tls_cluster.cert),
                          "distributed.comm.tls.client.key": str(tls_cluster.key)}):
        tcement.sweep("s.yaml", scheduler=tls_cluster.address, out=out, log=msgs.append)
    assert "1 done before, 0 to run on 1 workers" in msgs[0], msgs


def _expired_and_encrypted(d: Path, ca_pem: Path, ca_key: Path):
    """A certificate signed by the cluster CA that expired yesterday, and a passphrase-protected key."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    ca = x509.load_pem_x509_certificate(ca_pem.read_bytes())
    signer = serialization.load_pem_private_key(ca_key.read_bytes(), password=None)
    key = ec.generate_private_key(ec.SECP256R1())
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "old")]))
            .issuer_name(ca.subject).public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(days=30)).not_valid_after(now - datetime.timedelta(days=1))
            .sign(signer, hashes.SHA256()))
    (d / "old.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    (d / "old.key").write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                                  serialization.NoEncryption()))
    (d / "locked.key").write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                                     serialization.BestAvailableEncryption(b"secret")))


def test_bad_tls_input_is_one_line_exit_2_and_writes_nothing(tls_cluster, sweep_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    for name in ("tiny.yaml", "s.yaml"):
        shutil.copy(sweep_dir / name, tmp_path / name)
    c = tls_cluster
    _expired_and_encrypted(tmp_path, c.dir / "certs" / "ca.pem", c.dir / "certs" / "ca.key")
    good = _tls_args(c.ca, c.cert, c.key)
    tcp = c.address.replace("tls://", "tcp://")
    cases = [
        ([], "only lets in clients with a certificate"),  # a client without certificates
        (["--tls-ca-file", str(c.ca)], "--tls-cert not given"),
        (_tls_args(c.other_ca, c.other_cert, c.other_key), f"--tls-ca-file {c.other_ca}: does not sign the "
                                                           "certificate of the scheduler"),  # another CA's
        (_tls_args(c.ca, c.other_cert, c.other_key), "the scheduler refused this client's certificate"),
        (_tls_args(c.ca, c.cert, c.other_key), f"--tls-key {c.other_key}: does not match the certificate"),
        (_tls_args(c.ca, "nothing.pem", c.key), "--tls-cert nothing.pem: no such file"),
        (_tls_args(c.ca, c.cert, tmp_path), "not a file"),
        (_tls_args("tiny.yaml", c.cert, c.key), "--tls-ca-file tiny.yaml: holds no PEM certificate"),
        (_tls_args(c.ca, c.key, c.key), "holds no PEM certificate"),
        (_tls_args(c.ca, c.cert, c.cert), "holds no PEM private key"),
        (_tls_args(c.ca, c.cert, "locked.key"), "--tls-key locked.key: the key is protected by a passphrase"),
        (_tls_args(c.ca, "old.pem", "old.key"), "--tls-cert old.pem: the certificate expired on"),
    ]
    for args, needle in cases:
        _one_line_exit_2(["sweep", "s.yaml", "--scheduler", c.address, *args], needle, tmp_path, capsys)
    _one_line_exit_2(["sweep", "s.yaml", "--scheduler", tcp, *good], "go with a tls:// scheduler address", tmp_path,
                     capsys)
    _one_line_exit_2(["sweep", "s.yaml", *good], "certificates for a tls:// --scheduler", tmp_path, capsys)
    _one_line_exit_2(["sweep", "s.yaml", "--scheduler", c.address, *good, "--dashboard", "9000"],
                     "the dashboard is the scheduler's", tmp_path, capsys)
    _one_line_exit_2(["sweep", "s.yaml", "--dashboard", "x:y"], "--dashboard x:y: give PORT", tmp_path, capsys)
    # the same from Python: a Security without a client certificate
    from distributed import Security

    with pytest.raises(tcement.sweep.SweepError, match="security.tls_client_cert not given") as e:
        tcement.sweep("s.yaml", scheduler=c.address, security=Security(tls_ca_file=str(c.ca), require_encryption=True))
    assert "\n" not in str(e.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["tiny.yaml", "s.yaml", "old.pem", "old.key",
                                                                 "locked.key"])


def _one_line_exit_2(argv, needle, folder, capsys):
    before = sorted(p.name for p in folder.iterdir())
    rc = main(argv)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, (argv, err)
    assert len(lines) == 1 and lines[0].startswith("tcement: error: ") and needle in lines[0], (argv, err)
    assert sorted(p.name for p in folder.iterdir()) == before, argv


def test_a_plain_tcp_scheduler_off_this_machine_gets_a_warning_line(tmp_path, sweep_dir, monkeypatch, capsys):
    for loopback in ("tcp://127.0.0.1:8786", "localhost:8786", "tcp://[::1]:8786", "tls://192.0.2.1:8786"):
        assert plain_tcp_warning(loopback) is None, loopback
    for remote in ("tcp://192.0.2.1:8786", "192.0.2.1:8786", "tcp://0.0.0.0:8786"):
        w = plain_tcp_warning(remote)
        assert w and "unencrypted and unauthenticated" in w and "--tls-ca-file" in w and "\n" not in w, remote
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("tcement.sweep.cluster.CONNECT_TIMEOUT_S", 1.0)
    shutil.copy(sweep_dir / "tiny.yaml", tmp_path / "tiny.yaml")
    shutil.copy(sweep_dir / "s.yaml", tmp_path / "s.yaml")
    rc = main(["sweep", "s.yaml", "--scheduler", "tcp://192.0.2.1:8786"])  # TEST-NET-1: nobody answers
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 2, lines
    assert lines[0].startswith("tcement: warning: --scheduler tcp://192.0.2.1:8786 is plain TCP"), lines
    assert lines[1].startswith("tcement: error: --scheduler tcp://192.0.2.1:8786: cannot reach"), lines


def test_no_dashboard_serves_nothing_and_a_local_cluster_can_use_tls(tls_cluster, sweep_dir, monkeypatch):
    assert dashboard_address("8787") == "127.0.0.1:8787"
    assert dashboard_address(":9000") == "127.0.0.1:9000"
    assert dashboard_address("0") == "127.0.0.1:0"
    assert dashboard_address("0.0.0.0:8787") == "0.0.0.0:8787"
    assert dashboard_address("localhost:0") == "localhost:0"
    for bad in ("[::1]:0", "x:y", "70000", ""):
        with pytest.raises(tcement.sweep.SweepError, match="--dashboard"):
            dashboard_address(bad)
    assert dashboard_address(None) is None and dashboard_address(False) is None
    from distributed import Security

    with pytest.raises(tcement.sweep.SweepError, match="scheduler's and workers' certificates"):
        open_client(workers=1, security=tls_cluster.security)  # a client's certificate only
    # --no-dashboard: Dask's scheduler still opens its HTTP server; it takes a free port on loopback
    # and serves no page at all (not the dashboard, not /info with the workers' logs).
    # security=Security.temporary(): the local cluster speaks TLS, and lets in no client without its certificate
    client, cluster = open_client(workers=1, dashboard=None, security=Security.temporary())
    try:
        http = cluster.scheduler.http_server
        assert is_loopback_host(http.address) and http.port != 8787, (http.address, http.port)
        for path in ("/status", "/info/main/workers.html", "/health", "/metrics"):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(f"http://127.0.0.1:{http.port}{path}", timeout=30)
            assert e.value.code == 404, path
        assert dashboard_text(client, off=True) == "off"
        address = cluster.scheduler_address
        assert address.startswith("tls://127.0.0.1:"), address
        assert list(client.scheduler_info()["workers"])[0].startswith("tls://127.0.0.1:")
        assert client.submit(sum, [40, 2]).result(timeout=120) == 42
        monkeypatch.chdir(sweep_dir)
        with pytest.raises(tcement.sweep.SweepError, match="does not sign the certificate of the scheduler"):
            tcement.sweep("s.yaml", scheduler=address, out=sweep_dir / "never",
                          security=Security(tls_ca_file=str(tls_cluster.ca), tls_client_cert=str(tls_cluster.cert),
                                            tls_client_key=str(tls_cluster.key), require_encryption=True))
        assert not (sweep_dir / "never").exists()
    finally:
        client.close()
        cluster.close()
