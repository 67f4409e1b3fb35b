"""Who may talk to the sweep's Dask scheduler: TLS certificates, their checks, and plain-TCP warnings.

A Dask scheduler runs whatever code its clients send, so a scheduler reachable from the network
must authenticate them. Dask's answer is mutual TLS: the scheduler, its workers and its clients
each hold a certificate signed by one cluster CA and refuse any peer whose certificate that CA did
not sign. ``tcement sweep --scheduler tls://HOST:PORT --tls-ca-file CA --tls-cert CERT --tls-key
KEY`` (the option names of ``dask scheduler`` and ``dask worker``) builds that client side as a
``distributed.Security(require_encryption=True)``; without the options, Dask's own configuration
(``distributed.comm.tls.ca-file``, ``.client.cert``, ``.client.key``) applies as it does for any
Dask client.

Everything a user can get wrong is reported in one line naming the option (or config key) and
the file: a missing or unreadable file, a file that is not PEM, a key that does not belong to the
certificate, a passphrase-protected key, an expired certificate, TLS options with a ``tcp://``
address, and, after a failed connection, a CA that does not sign the scheduler's certificate or
a scheduler that refuses this client's certificate (found by a TLS handshake of our own, since
Dask's errors do not say which side refused).
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import socket
import ssl

from .spec import SweepError

__all__ = ["tls_options_security", "client_security", "check_client_files", "plain_tcp_warning",
           "explain_tls_failure", "is_loopback_host", "scheme_host_port", "OPTION_NAMES"]

#: How the CLI names the client fields of ``distributed.Security``.
OPTION_NAMES = {"tls_ca_file": "--tls-ca-file", "tls_client_cert": "--tls-cert", "tls_client_key": "--tls-key"}
#: Dask's configuration keys for the same fields.
CONFIG_KEYS = {"tls_ca_file": "distributed.comm.tls.ca-file", "tls_client_cert": "distributed.comm.tls.client.cert",
               "tls_client_key": "distributed.comm.tls.client.key"}
_DEFAULT_PORT = 8786


def scheme_host_port(address: str) -> tuple[str, str, int]:
    """``tls://HOST:PORT`` -> ("tls", HOST, PORT); no scheme means tcp, no port 8786 (Dask's)."""
    scheme, _, rest = address.partition("://") if "://" in address else ("tcp", "", address)
    rest = rest.rstrip("/")
    if rest.startswith("["):  # [IPv6]:PORT
        host, _, tail = rest[1:].partition("]")
        port = tail[1:] if tail.startswith(":") else ""
    elif rest.count(":") == 1:
        host, port = rest.split(":")
    else:
        host, port = rest, ""
    try:
        p = int(port) if port else _DEFAULT_PORT
    except ValueError:
        raise SweepError(f"{address}: the port {port!r} is not a number") from None
    return scheme.lower(), host, p


def is_loopback_host(host: str) -> bool:
    """True when every address ``host`` resolves to is a loopback one (127.0.0.0/8, ::1)."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None)
    except (OSError, UnicodeError):
        return False
    ips = {i[4][0].split("%")[0] for i in infos}
    return bool(ips) and all(ipaddress.ip_address(ip).is_loopback for ip in ips)


def plain_tcp_warning(address: str, label: str = "--scheduler") -> str | None:
    """The warning line for an unencrypted scheduler outside this machine, else None."""
    scheme, host, _ = scheme_host_port(address)
    if scheme != "tcp" or is_loopback_host(host):
        return None
    return (f"tcement: warning: {label} {address} is plain TCP, unencrypted and unauthenticated (whoever reaches that "
            "scheduler can run code on its workers); use a tls:// scheduler with --tls-ca-file CA --tls-cert CERT "
            "--tls-key KEY (see the README's cluster recipe)")


def tls_options_security(ca_file=None, cert=None, key=None):
    """A client ``distributed.Security`` from the CLI's three options, or None when none is given.
    Fields not given come from Dask's config, as for ``dask worker``'s options."""
    given = {k: v for k, v in (("tls_ca_file", ca_file), ("tls_client_cert", cert), ("tls_client_key", key))
             if v is not None}
    if not given:
        return None
    from distributed import Security

    return Security(require_encryption=True, **{k: os.fspath(v) for k, v in given.items()})


def _names(security, cli: bool) -> dict:
    """How to name each client field in a message: the CLI option, Dask's config key, or the attribute."""
    import dask

    out = {}
    for field, opt in OPTION_NAMES.items():
        val = getattr(security, field, None)
        if val is not None and val == dask.config.get(CONFIG_KEYS[field], None):
            out[field] = f"{opt} (Dask config {CONFIG_KEYS[field]})" if cli else f"Dask config {CONFIG_KEYS[field]}"
        else:
            out[field] = opt if cli else f"security.{field}"
    return out


def client_security(address: str, label: str, security=None, cli: bool = True):
    """The ``distributed.Security`` to connect to ``address`` with, its client files checked for tls://.

    ``security``: one built from the CLI options or given from Python; None takes Dask's config."""
    from distributed import Security

    scheme, _, _ = scheme_host_port(address)
    if scheme != "tls":
        if security is not None and (security.require_encryption or security.tls_ca_file):
            how = "--tls-ca-file, --tls-cert and --tls-key go" if cli else "security= goes"
            raise SweepError(f"{label} {address}: {how} with a tls:// scheduler address, not {scheme}:// (the "
                             f"connection would not be encrypted); use tls://HOST:PORT")
        if security is None:
            security = Security()
            if security.require_encryption:
                raise SweepError(f"{label} {address}: Dask's config distributed.comm.require-encryption is true, "
                                 f"so the scheduler must be a tls:// address, not {scheme}://")
        return security
    if security is None:
        security = Security()
    check_client_files(security, address, label, cli=cli)
    return security


class _Encrypted(Exception):
    pass


def _no_passphrase():
    raise _Encrypted


def _in_memory(value: str) -> bool:
    return "\n" in value  # Dask's convention: PEM text instead of a path


def _check_file(name: str, path: str) -> None:
    if _in_memory(path):
        return
    if not os.path.exists(path):
        raise SweepError(f"{name} {path}: no such file")
    if not os.path.isfile(path):
        raise SweepError(f"{name} {path}: not a file")
    try:
        with open(path, "rb") as f:
            f.read(1)
    except OSError as e:
        raise SweepError(f"{name} {path}: cannot be read ({e.strerror or e})") from None


def _ssl_reason(e: ssl.SSLError) -> str:
    return " ".join(str(getattr(e, "reason", None) or e).replace("_", " ").lower().split())


def check_client_files(security, address: str, label: str, cli: bool = True) -> None:
    """Raise SweepError (one line) unless the client side of ``security`` can make a TLS context."""
    names = _names(security, cli)
    ca, cert, key = security.tls_ca_file, security.tls_client_cert, security.tls_client_key
    if not ca or not cert:
        missing = [names[f] for f, v in (("tls_ca_file", ca), ("tls_client_cert", cert)) if not v]
        how = ("--tls-ca-file CA --tls-cert CERT --tls-key KEY (or Dask's config distributed.comm.tls.ca-file, "
               ".client.cert, .client.key)") if cli else \
            "security=distributed.Security(tls_ca_file=..., tls_client_cert=..., tls_client_key=...)"
        raise SweepError(f"{label} {address}: a TLS scheduler only lets in clients with a certificate signed by its "
                         f"CA; {' and '.join(missing)} not given: give {how}")
    for field, value in (("tls_ca_file", ca), ("tls_client_cert", cert), ("tls_client_key", key)):
        if value:
            _check_file(names[field], value)
    shown = {f: ("(in memory)" if _in_memory(v) else v) if v else "" for f, v in
             (("tls_ca_file", ca), ("tls_client_cert", cert), ("tls_client_key", key))}
    try:
        if _in_memory(ca):
            ctx = ssl.create_default_context(cadata=ca)
        else:
            ctx = ssl.create_default_context(cafile=ca)
    except (ssl.SSLError, ValueError) as e:
        raise SweepError(f"{names['tls_ca_file']} {shown['tls_ca_file']}: holds no PEM certificate "
                         f"({_ssl_reason(e) if isinstance(e, ssl.SSLError) else e})") from None
    if _in_memory(cert) or (key and _in_memory(key)):
        return  # Dask writes in-memory PEM to files itself; Security.temporary() is consistent
    cert_name = f"{names['tls_client_cert']} {cert}"
    key_name = f"{names['tls_client_key']} {key}" if key else f"{cert_name} (no {names['tls_client_key']} given)"
    parsed = _load_cert(cert_name, cert)
    with open(key or cert, "rb") as f:
        if b"PRIVATE KEY-----" not in f.read():
            raise SweepError(f"{key_name}: holds no PEM private key")
    try:
        ctx.load_cert_chain(cert, key or None, password=_no_passphrase)
    except _Encrypted:
        raise SweepError(f"{key_name}: the key is protected by a passphrase, which Dask cannot ask for; write an "
                         f"unencrypted copy readable by you only (openssl pkey -in KEY -out KEY.plain)") from None
    except ssl.SSLError as e:
        why = _ssl_reason(e)
        if "mismatch" in why:
            raise SweepError(f"{key_name}: does not match the certificate {cert_name} (the key of another "
                             "certificate)") from None
        raise SweepError(f"{key_name}: not a usable private key for {cert_name} ({why})") from None
    _check_dates(cert_name, parsed)


def _load_cert(name: str, path: str):
    from cryptography import x509

    with open(path, "rb") as f:
        data = f.read()
    try:
        return x509.load_pem_x509_certificate(data)
    except ValueError:
        raise SweepError(f"{name}: holds no PEM certificate") from None


def _check_dates(name: str, cert) -> None:
    now = datetime.datetime.now(datetime.timezone.utc)
    if cert.not_valid_after_utc < now:
        raise SweepError(f"{name}: the certificate expired on {cert.not_valid_after_utc:%Y-%m-%d %H:%M} UTC; "
                         "make a new one with the same CA (python -m tcement.sweep.certs DIR --name NAME)")
    if cert.not_valid_before_utc > now:
        raise SweepError(f"{name}: the certificate is not valid before "
                         f"{cert.not_valid_before_utc:%Y-%m-%d %H:%M} UTC (check this machine's clock)")


def explain_tls_failure(address: str, security, label: str = "--scheduler", cli: bool = True,
                        timeout: float = 5.0) -> str | None:
    """After Dask failed to connect to a tls:// scheduler: which side refused, found by a handshake
    with Dask's own client context. A one-line reason, or None when the handshake goes through."""
    names = _names(security, cli)
    _, host, port = scheme_host_port(address)
    try:
        ctx = security.get_connection_args("client")["ssl_context"]
    except Exception:
        return None
    if ctx is None:
        return None
    try:
        raw = socket.create_connection((host, port), timeout=timeout)
    except OSError:
        return None  # not reachable: Dask's own message says so
    ca = security.tls_ca_file
    ca_shown = "(in memory)" if ca and _in_memory(ca) else ca
    cert = security.tls_client_cert
    cert_shown = "(in memory)" if cert and _in_memory(cert) else cert
    try:
        with ctx.wrap_socket(raw, server_hostname=host or None) as s:
            try:
                s.settimeout(timeout)
                got = s.recv(1)  # the scheduler speaks first (its Dask handshake) once it accepts us
            except socket.timeout:
                return None
            except (ssl.SSLError, OSError) as e:
                why = _ssl_reason(e) if isinstance(e, ssl.SSLError) else (getattr(e, "strerror", None) or str(e))
                return _refused(label, address, f"{names['tls_client_cert']} {cert_shown}", why)
            if not got:
                return _refused(label, address, f"{names['tls_client_cert']} {cert_shown}",
                                "it closed the connection after the TLS handshake")
            return None
    except ssl.SSLCertVerificationError as e:
        why = " ".join(str(getattr(e, "verify_message", "") or _ssl_reason(e)).split())
        return (f"{names['tls_ca_file']} {ca_shown}: does not sign the certificate of the scheduler at {address} "
                f"({why}); use the CA file the cluster's certificates were made with")
    except ssl.SSLError as e:
        why = _ssl_reason(e)
        if "wrong version" in why or "record layer" in why or "http request" in why:
            return (f"{label} {address}: the scheduler does not speak TLS ({why}); is it a plain tcp:// "
                    "scheduler? Start it with `dask scheduler --protocol tls --tls-ca-file ... --tls-cert ... "
                    "--tls-key ...`")
        return _refused(label, address, f"{names['tls_client_cert']} {cert_shown}", why)
    except OSError:
        return None


def _refused(label: str, address: str, cert: str, why: str) -> str:
    """The scheduler turned this client's certificate down (TLS 1.3 says so after the handshake)."""
    hint = "check it with the scheduler's CA: openssl verify -CAfile CA CERT"
    if any(w in why for w in ("unknown ca", "certificate required", "bad certificate", "closed the connection")):
        hint = "it is not signed by the CA that the scheduler trusts (the scheduler's --tls-ca-file)"
    return f"{label} {address}: the scheduler refused this client's certificate {cert} ({why}): {hint}"

