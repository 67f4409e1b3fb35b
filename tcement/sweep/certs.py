"""Certificates for a TLS Dask cluster: ``python -m tcement.sweep.certs DIR [--name NAME ...]``.

Writes a cluster CA (``ca.pem``, and its private key ``ca.key``) and, for each name, a
certificate signed by it with its key (``NAME.pem``, ``NAME.key``; default name ``dask``), for
``dask scheduler``, ``dask worker`` and ``tcement sweep``'s ``--tls-ca-file ca.pem --tls-cert
NAME.pem --tls-key NAME.key``. Keys are ECDSA P-256, written readable by their owner only.
Dask checks that a peer's certificate is signed by the CA, not its host name, so one
certificate can serve every machine; give machines their own names to hand out fewer copies.

An existing CA in DIR is reused, so ``--name`` adds certificates to a cluster later; an
existing certificate of the same name is refused unless ``--force``. Only ``ca.key`` can make
new certificates: keep it off the cluster. The same steps with the ``openssl`` command are in
the README (Parameter sweeps, cluster recipe).
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import sys
from pathlib import Path

__all__ = ["make_certs", "main", "CertError"]

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")


class CertError(ValueError):
    """Bad input to make_certs; one line naming the file or option."""


def _write_private(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def _write_public(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _key_pem(key) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _new_key():
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1())


def _load_ca(folder: Path):
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    try:
        ca = x509.load_pem_x509_certificate((folder / "ca.pem").read_bytes())
        key = serialization.load_pem_private_key((folder / "ca.key").read_bytes(), password=None)
    except (OSError, ValueError, TypeError) as e:
        raise CertError(f"{folder}/ca.pem, ca.key: cannot be read as a CA certificate and its unencrypted key "
                        f"({' '.join(str(e).split())[:120]}); move them away to make a new CA") from None
    if ca.public_key().public_numbers() != key.public_key().public_numbers():
        raise CertError(f"{folder}/ca.key: does not match {folder}/ca.pem")
    return ca, key


def _new_ca(days: int):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import NameOID

    key = _new_key()
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "tcement dask cluster CA")])
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5)).not_valid_after(now + datetime.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))
    return cert, key


def _new_leaf(name: str, ca, ca_key, days: int):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    key = _new_key()
    now = datetime.datetime.now(datetime.timezone.utc)
    end = min(now + datetime.timedelta(days=days), ca.not_valid_after_utc)
    cert = (x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
            .issuer_name(ca.subject).public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5)).not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=False,
                                         crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .add_extension(x509.SubjectAlternativeName([x509.DNSName(name)]), critical=False)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))
    return cert, key


def make_certs(folder, names=("dask",), days: int = 365, force: bool = False) -> dict:
    """Write (or reuse) the CA in ``folder`` and one certificate per name. Returns
    ``{"ca": Path, "ca_key": Path, "made_ca": bool, "certs": {name: (cert Path, key Path)}}``."""
    from cryptography.hazmat.primitives import serialization

    folder = Path(folder)
    names = list(names) or ["dask"]
    for n in names:
        if not _NAME.match(n) or n in ("ca",):
            raise CertError(f"--name {n!r}: use letters, digits, '.', '_' or '-' (up to 64, not 'ca')")
    if len(set(names)) != len(names):
        raise CertError(f"--name: given twice ({', '.join(sorted(n for n in set(names) if names.count(n) > 1))})")
    if not isinstance(days, int) or days < 1:
        raise CertError(f"--days must be a whole number of days >= 1, got {days!r}")
    if folder.exists() and not folder.is_dir():
        raise CertError(f"{folder}: exists and is not a folder")
    for n in names:
        taken = [p for p in (folder / f"{n}.pem", folder / f"{n}.key") if p.exists()]
        if taken and not force:
            raise CertError(f"{taken[0]}: exists; give --force to replace the certificate {n!r} (the CA is kept)")
    have_ca = [p.exists() for p in (folder / "ca.pem", folder / "ca.key")]
    if any(have_ca) and not all(have_ca):
        missing = "ca.key" if have_ca[0] else "ca.pem"
        raise CertError(f"{folder}/{missing}: missing beside its pair; without both the CA cannot sign (move the "
                        "other one away to make a new CA)")
    folder.mkdir(parents=True, exist_ok=True)
    made_ca = not all(have_ca)
    if made_ca:
        ca, ca_key = _new_ca(days)
        _write_private(folder / "ca.key", _key_pem(ca_key))
        _write_public(folder / "ca.pem", ca.public_bytes(serialization.Encoding.PEM))
    else:
        ca, ca_key = _load_ca(folder)
    certs = {}
    for n in names:
        cert, key = _new_leaf(n, ca, ca_key, days)
        _write_private(folder / f"{n}.key", _key_pem(key))
        _write_public(folder / f"{n}.pem", cert.public_bytes(serialization.Encoding.PEM))
        certs[n] = (folder / f"{n}.pem", folder / f"{n}.key")
    return {"ca": folder / "ca.pem", "ca_key": folder / "ca.key", "made_ca": made_ca, "certs": certs}


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def main(argv=None) -> int:
    p = _Parser(prog="python -m tcement.sweep.certs",
                description="Make a CA and certificates for a TLS Dask cluster (dask scheduler, dask worker, "
                            "tcement sweep --tls-ca-file/--tls-cert/--tls-key).")
    p.add_argument("folder", metavar="DIR", help="where to write ca.pem, ca.key, NAME.pem, NAME.key")
    p.add_argument("--name", action="append", default=[], metavar="NAME",
                   help="a certificate to make (repeatable; default: dask)")
    p.add_argument("--days", type=int, default=365, help="validity in days (default 365)")
    p.add_argument("--force", action="store_true", help="replace existing certificates of these names")
    ns = p.parse_args(argv)
    try:
        made = make_certs(ns.folder, ns.name or ["dask"], days=ns.days, force=ns.force)
    except CertError as e:
        print(f"{p.prog}: error: {e}", file=sys.stderr)
        return 2
    ca = made["ca"]
    print(f"{ca} ({'new CA' if made['made_ca'] else 'existing CA'}; its key {made['ca_key']} signs new "
          "certificates: keep it off the cluster)")
    for n, (cert, key) in made["certs"].items():
        print(f"{n}: --tls-ca-file {ca} --tls-cert {cert} --tls-key {key}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
