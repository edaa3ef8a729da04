"""User-supplied certificates for secured mode, checked at the edge (exit 2 naming the file and the reason).

``capture run --secure --tls-dir DIR`` takes ``DIR/ca.pem`` and, for the router and every service, ``<name>.pem``
and ``<name>.key`` (the router's name is ``capture-router``, as in a generated ``<out>/tls/``), instead of making
a run CA. ``capture service NAME`` takes ``--tls-dir DIR`` (``ca.pem``, ``NAME.pem``, ``NAME.key``) or the three
files by ``--tls-ca/--tls-cert/--tls-key``. Before anything starts each certificate must:

- be a readable PEM certificate, the CA one a CA (basic constraints), the key a PEM private key that matches it;
- be valid now (``not_valid_before`` <= now <= ``not_valid_after``): zenoh would refuse the handshake mid-run;
- be signed by the CA: the router accepts only certificates of that CA, so another CA's would never connect;
- carry subject alternative names, the router's naming every host a service dials (zenoh verifies the name);
- have the service's name as its common name: the access control (deploy/security.py) grants rights by it.

The CA's key is not needed and should not be there: whoever holds it can mint a certificate for any service.
"""

from __future__ import annotations

import datetime
import ipaddress
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.x509.oid import NameOID

from services.runtime.session import TlsFiles

from .security import ROUTER_NAME, Credentials

CA_FILE = "ca.pem"


class CredentialError(ValueError):
    """A user-supplied certificate or key that secured mode cannot use; the message names the file."""


def files_in(folder: Path, name: str) -> TlsFiles:
    """The CA, certificate and key of ``name`` in a ``--tls-dir`` folder."""
    return TlsFiles(ca=str(folder / CA_FILE), cert=str(folder / f"{name}.pem"), key=str(folder / f"{name}.key"))


def load_run_credentials(folder: Path, services: list[str], hosts: list[str], now=None) -> Credentials:
    """A whole run's credentials from ``folder``, every file checked (module docstring); the router's
    certificate must name every one of ``hosts``."""
    if not folder.is_dir():
        raise CredentialError(f"--tls-dir {folder}: not a folder")
    router = files_in(folder, ROUTER_NAME)
    check_files(router, None, hosts, now)
    creds = {name: files_in(folder, name) for name in services}
    for name, tls in creds.items():
        check_files(tls, name, [], now)
    return Credentials(ca=folder / CA_FILE, router=router, services=creds)


def check_files(tls: TlsFiles, common_name: str | None, hosts: list[str], now=None) -> None:
    """One session's CA, certificate and key (``common_name``: the service it must name; None for the router)."""
    now = now or datetime.datetime.now(datetime.UTC)
    ca = _certificate(Path(tls.ca))
    if not _is_ca(ca):
        raise CredentialError(f"{tls.ca}: not a CA certificate (no basic constraints with ca=true)")
    _check_valid(Path(tls.ca), ca, now)
    cert = _certificate(Path(tls.cert))
    _check_valid(Path(tls.cert), cert, now)
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        raise CredentialError(
            f"{tls.cert}: not signed by the CA {tls.ca} (issuer {cert.issuer.rfc4514_string()})"
        ) from None
    _check_names(Path(tls.cert), cert, common_name, hosts)
    _check_key(Path(tls.key), Path(tls.cert), cert)


def _certificate(path: Path) -> x509.Certificate:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CredentialError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    try:
        return x509.load_pem_x509_certificate(data)
    except ValueError as exc:
        raise CredentialError(f"{path}: not a PEM certificate: {exc}") from None


def _is_ca(cert: x509.Certificate) -> bool:
    try:
        return bool(cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca)
    except x509.ExtensionNotFound:
        return False


def _check_valid(path: Path, cert: x509.Certificate, now: datetime.datetime) -> None:
    if now < cert.not_valid_before_utc:
        raise CredentialError(f"{path}: not valid before {cert.not_valid_before_utc:%Y-%m-%d %H:%M:%S} UTC")
    if now > cert.not_valid_after_utc:
        raise CredentialError(f"{path}: expired on {cert.not_valid_after_utc:%Y-%m-%d %H:%M:%S} UTC")


def _check_names(path: Path, cert: x509.Certificate, common_name: str | None, hosts: list[str]) -> None:
    if common_name is not None:
        names = [a.value for a in cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)]
        if names != [common_name]:
            raise CredentialError(f"{path}: common name {', '.join(map(str, names)) or 'none'}, expected "
                                  f"{common_name!r} (the router's access control grants rights by it)")  # fmt: skip
    try:
        sans = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        raise CredentialError(f"{path}: no subject alternative names (zenoh's TLS needs them)") from None
    named = {str(ip) for ip in sans.get_values_for_type(x509.IPAddress)} | set(sans.get_values_for_type(x509.DNSName))
    if missing := [h for h in hosts if _canonical(h) not in named]:
        raise CredentialError(f"{path}: its subject alternative names lack {', '.join(missing)} (an address a "
                              f"service dials: zenoh checks the router's certificate names it)")  # fmt: skip


def _canonical(host: str) -> str:
    try:
        return str(ipaddress.ip_address(host))
    except ValueError:
        return host


def _check_key(key_path: Path, cert_path: Path, cert: x509.Certificate) -> None:
    try:
        key = serialization.load_pem_private_key(key_path.read_bytes(), password=None)
    except OSError as exc:
        raise CredentialError(f"{key_path}: cannot read it: {exc.strerror or exc}") from None
    except (ValueError, TypeError) as exc:
        raise CredentialError(f"{key_path}: not an unencrypted PEM private key: {exc}") from None
    spki = serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo
    if key.public_key().public_bytes(*spki) != cert.public_key().public_bytes(*spki):
        raise CredentialError(f"{key_path}: does not match the certificate {cert_path}")
