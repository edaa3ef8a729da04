"""User-supplied certificates (``--tls-dir``, ``--tls-ca/--tls-cert/--tls-key``) are checked at the edge: a missing
file, another CA, an expired certificate, no SANs, a wrong common name or key: exit 2 naming the file and reason,
before anything starts."""

from __future__ import annotations

import datetime
import ipaddress
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from deploy import cli
from deploy.security import ROUTER_NAME
from deploy.user_credentials import CredentialError, files_in, load_run_credentials
from services.runtime.graph import load_graph

SERVICES = list(load_graph().services)
NOW = datetime.datetime.now(datetime.UTC)
DAY = datetime.timedelta(days=1)


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _pem(obj) -> bytes:
    if isinstance(obj, x509.Certificate):
        return obj.public_bytes(serialization.Encoding.PEM)
    return obj.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())  # fmt: skip


class Authority:
    """A CA that signs whatever a test asks for, good or bad."""

    def __init__(self, name: str = "test CA"):
        self.key = ec.generate_private_key(ec.SECP256R1())
        self.name = _name(name)
        self.cert = (
            self._builder(self.name, self.key.public_key(), NOW - DAY, NOW + DAY)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .sign(self.key, hashes.SHA256())
        )

    def _builder(self, subject, public_key, start, end) -> x509.CertificateBuilder:
        return (x509.CertificateBuilder().subject_name(subject).issuer_name(self.name).public_key(public_key)
                .serial_number(x509.random_serial_number()).not_valid_before(start).not_valid_after(end))  # fmt: skip

    def issue(self, folder: Path, file: str, cn: str | None = None, hosts=("127.0.0.1", "localhost"),
              start=NOW - DAY, end=NOW + DAY) -> None:  # fmt: skip
        key = ec.generate_private_key(ec.SECP256R1())
        builder = self._builder(_name(cn or file), key.public_key(), start, end)
        if hosts:
            names = [_host(h) for h in hosts]
            builder = builder.add_extension(x509.SubjectAlternativeName(names), critical=False)
        (folder / f"{file}.pem").write_bytes(_pem(builder.sign(self.key, hashes.SHA256())))
        (folder / f"{file}.key").write_bytes(_pem(key))

    def folder(self, folder: Path) -> Path:
        """A complete, good --tls-dir: ca.pem, the router's and every service's certificate and key."""
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "ca.pem").write_bytes(_pem(self.cert))
        for name in (ROUTER_NAME, *SERVICES):
            self.issue(folder, name)
        return folder


def _host(h: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(h))
    except ValueError:
        return x509.DNSName(h)


@pytest.fixture
def ca():
    return Authority()


def test_a_good_folder_gives_the_runs_credentials(ca, tmp_path):
    folder = ca.folder(tmp_path / "tls")
    creds = load_run_credentials(folder, SERVICES, ["127.0.0.1"])
    assert creds.router == files_in(folder, ROUTER_NAME) and set(creds.services) == set(SERVICES)
    assert creds.services["planner"].cert == str(folder / "planner.pem")


def _spoil(ca: Authority, folder: Path, how: str) -> str:
    """Make one file bad; returns the file and the reason the error must name."""
    if how == "missing":
        (folder / "planner.key").unlink()
        return "planner.key: cannot read it"
    if how == "other CA":
        Authority("another CA").issue(folder, "planner")
        return "planner.pem: not signed by the CA"
    if how == "expired":
        ca.issue(folder, "planner", start=NOW - 3 * DAY, end=NOW - DAY)
        return "planner.pem: expired on"
    if how == "no SAN":
        ca.issue(folder, "planner", hosts=())
        return "planner.pem: no subject alternative names"
    if how == "common name":
        ca.issue(folder, "planner", cn="capture")
        return "planner.pem: common name capture, expected 'planner'"
    if how == "wrong key":
        (folder / "planner.key").write_bytes((folder / "capture.key").read_bytes())
        return "planner.key: does not match the certificate"
    if how == "not PEM":
        (folder / "ca.pem").write_text("hello")
        return "ca.pem: not a PEM certificate"
    if how == "router SAN":
        ca.issue(folder, ROUTER_NAME, hosts=("localhost",))
        return f"{ROUTER_NAME}.pem: its subject alternative names lack 127.0.0.1"
    raise AssertionError(how)


HOW = ["missing", "other CA", "expired", "no SAN", "common name", "wrong key", "not PEM", "router SAN"]


@pytest.mark.parametrize("how", HOW)
def test_capture_run_refuses_a_bad_tls_dir_with_exit_2_naming_the_file_and_reason(ca, tmp_path, capsys, how):
    folder = ca.folder(tmp_path / "tls")
    reason = _spoil(ca, folder, how)
    out = tmp_path / "out"
    assert cli.main(["run", "--tls-dir", str(folder), "--out", str(out), "--camera-mode", "model"]) == 2
    err = capsys.readouterr().err
    assert reason in err, err
    assert not out.exists()  # refused before anything started


@pytest.mark.parametrize("how", ["expired", "other CA", "common name", "missing"])
def test_capture_service_refuses_bad_files_with_exit_2(ca, tmp_path, capsys, how):
    folder = ca.folder(tmp_path / "tls")
    reason = _spoil(ca, folder, how)
    base = ["service", "planner", "--run-id", "r1", "--mode", "client", "--connect", "tls/127.0.0.1:9"]
    assert cli.main([*base, "--tls-dir", str(folder)]) == 2
    assert reason in capsys.readouterr().err
    tls = files_in(folder, "planner")
    assert cli.main([*base, "--tls-ca", tls.ca, "--tls-cert", tls.cert, "--tls-key", tls.key]) == 2
    assert reason in capsys.readouterr().err


def test_a_router_certificate_must_name_the_hosts_services_dial(ca, tmp_path, capsys):
    folder = ca.folder(tmp_path / "tls")
    with pytest.raises(CredentialError, match=r"lack 10\.201\.1\.1"):
        load_run_credentials(folder, SERVICES, ["127.0.0.1", "10.201.1.1"])
    args = ["run", "--tls-dir", str(folder), "--out", str(tmp_path / "o"), "--router-listen", "tcp/10.201.1.1:7447"]
    assert cli.main(args) == 2
    assert "lack 10.201.1.1" in capsys.readouterr().err


def test_tls_dir_contradictions_are_bad_input(ca, tmp_path, capsys):
    folder = ca.folder(tmp_path / "tls")
    assert cli.main(["run", "--tls-dir", str(folder), "--no-secure", "--out", str(tmp_path / "o")]) == 2
    assert "--no-secure" in capsys.readouterr().err
    assert cli.main(["run", "--tls-dir", str(folder), "--out", str(tmp_path)]) == 2  # <out>/tls is cleared
    assert "the run's own tls/ folder" in capsys.readouterr().err
    assert cli.main(["run", "--tls-dir", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")]) == 2
    assert "not a folder" in capsys.readouterr().err
