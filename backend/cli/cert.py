"""``laseralign cert create [--out DIR] [--host NAME ...] [--days N]``: a self-signed TLS pair for a
shop without a certificate authority (``laseralign serve --tls-cert DIR/cert.pem --tls-key DIR/key.pem``).

The certificate names localhost, 127.0.0.1, ::1, this machine's host name and every ``--host``
(DNS names or IP addresses) as subject alternative names; the key is EC P-256, written 0600."""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import socket
import sys
from pathlib import Path


def _san(names: list[str]):
    from cryptography import x509

    out, seen = [], set()
    for n in names:
        if not n or n in seen:
            continue
        seen.add(n)
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(n)))
        except ValueError:
            out.append(x509.DNSName(n))
    return out


def make_self_signed(hosts: list[str], days: int = 825, now: dt.datetime | None = None) -> tuple[bytes, bytes]:
    """(certificate PEM, private key PEM) of a self-signed server certificate for ``hosts``
    (plus the loopback names). ``now`` is passed in for tests; default: the current UTC time."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    if days < 1:
        raise ValueError(f"--days must be at least 1, got {days}")
    now = now or dt.datetime.now(dt.UTC)
    key = ec.generate_private_key(ec.SECP256R1())
    names = ["localhost", "127.0.0.1", "::1", *hosts]
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, hosts[0] if hosts else "localhost"),
                         x509.NameAttribute(NameOID.ORGANIZATION_NAME, "laseralign (self-signed)")])
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5)).not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.SubjectAlternativeName(_san(names)), critical=False)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
            .sign(key, hashes.SHA256()))
    key_pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                serialization.NoEncryption())
    return cert.public_bytes(serialization.Encoding.PEM), key_pem


def write_pair(out: Path, hosts: list[str], days: int = 825) -> tuple[Path, Path]:
    cert_pem, key_pem = make_self_signed(hosts, days)
    out.mkdir(parents=True, exist_ok=True)
    cert_f, key_f = out / "cert.pem", out / "key.pem"
    cert_f.write_bytes(cert_pem)
    fd = os.open(key_f, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(key_pem)
    os.chmod(key_f, 0o600)
    return cert_f, key_f


def _create(args) -> int:
    hosts = list(args.host or [])
    if not args.no_hostname:
        hosts.append(socket.gethostname())
    cert_f, key_f = write_pair(Path(args.out), hosts, args.days)
    print(f"certificate: {cert_f}\nkey:         {key_f}", flush=True)
    print(f"serve with:  laseralign serve --host 0.0.0.0 --tls-cert {cert_f} --tls-key {key_f}", flush=True)
    print("the tablet's browser warns once about a self-signed certificate: install cert.pem on it as trusted",
          file=sys.stderr)
    return 0


def register(sub) -> None:
    p = sub.add_parser("cert", help="TLS certificates")
    csub = p.add_subparsers(dest="cert_cmd", required=True)
    c = csub.add_parser("create", help="make a self-signed certificate and key (cert.pem, key.pem)")
    c.add_argument("--out", default="var/tls", help="folder for cert.pem and key.pem (default var/tls)")
    c.add_argument("--host", action="append", default=None, metavar="NAME",
                   help="a DNS name or IP address the tablet uses to reach this machine (repeatable)")
    c.add_argument("--days", type=int, default=825, help="validity in days (default 825)")
    c.add_argument("--no-hostname", action="store_true", help="do not add this machine's host name")
    c.set_defaults(func=_create)
