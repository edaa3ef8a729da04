"""Secured mode (``capture run --secure``; on by default across hosts): mutual TLS and per-topic access control.

- **Credentials.** At launch a run CA is made (EC P-256, valid for a day) and one certificate per service plus
  one for the router, each with the service's name as its common name and subject alternative names for
  127.0.0.1, localhost and every host address the run uses (the router's certificate must name the address a
  client dials: zenoh verifies it). The CA's private key is never written: once the run's certificates are
  signed nobody can mint another, and a certificate of another run (another CA) is refused. Keys are written
  0600 into ``<out>/tls/``. Every link is TLS with ``enable_mtls`` on both sides, so a session without a
  certificate of this run cannot even connect.
- **Access control.** The router (the launcher's own session) enforces a policy derived from the graph with
  zenoh's ``access_control``, subjects by ``cert_common_names``, default deny: a service may put only on its own
  topics, subscribe to (and be sent) only its declared inputs and its clock, declare its own liveliness token
  and stats queryable and answer queries on it, and ask the world's stats queryable its tick (a restarted
  lockstep service rejoins there); the world may also query and watch the services' liveliness (it waits for
  them before tick 0). Everything else a client sends is dropped at the router, before it is
  routed or recorded. The launcher's session is local to the router and is not subject to the policy.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from messages import alive_key, alive_pattern, stats_key, topic_key
from services.runtime.graph import Graph
from services.runtime.session import TlsFiles

ROUTER_NAME = "capture-router"
VALIDITY = datetime.timedelta(days=1)
LOOPBACK = ("127.0.0.1", "localhost")


@dataclass(frozen=True)
class Credentials:
    ca: Path
    router: TlsFiles
    services: dict[str, TlsFiles]


def endpoint_host(endpoint: str) -> str:
    """``tls/10.0.0.1:7447`` -> ``10.0.0.1`` (IPv6 in brackets: ``tls/[::1]:7447`` -> ``::1``)."""
    address = endpoint.partition("/")[2].split("#")[0]
    host = address.rsplit(":", 1)[0]
    return host.strip("[]")


def as_tls(endpoint: str) -> str:
    """A ``tcp/`` endpoint as its ``tls/`` twin (secured mode speaks only TLS); others unchanged."""
    return "tls/" + endpoint[4:] if endpoint.startswith("tcp/") else endpoint


def san_hosts(endpoints: list[str]) -> list[str]:
    """Loopback and every concrete host the endpoints name (a wildcard listen address is nobody's name)."""
    hosts = list(LOOPBACK)
    for ep in endpoints:
        host = endpoint_host(ep)
        if host and host not in hosts and host not in ("0.0.0.0", "::"):
            hosts.append(host)
    return hosts


def make_credentials(folder: Path, services: list[str], hosts: list[str]) -> Credentials:
    """A run CA and a certificate per service and for the router, written into ``folder`` (keys 0600)."""
    folder.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.UTC)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = _name("capture run CA")
    ca = (
        _builder(ca_name, ca_name, ca_key.public_key(), now)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_key_usage(ca=True), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    ca_path = folder / "ca.pem"
    ca_path.write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    sans = x509.SubjectAlternativeName([_san(h) for h in hosts])

    def issue(cn: str) -> TlsFiles:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (
            _builder(_name(cn), ca_name, key.public_key(), now)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(_key_usage(ca=False), critical=True)
            .add_extension(sans, critical=False)
            .add_extension(
                x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                critical=False,
            )
            .sign(ca_key, hashes.SHA256())
        )
        cert_path, key_path = folder / f"{cn}.pem", folder / f"{cn}.key"
        cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        pem = key.private_bytes(
            serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
        )
        fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(pem)
        return TlsFiles(ca=str(ca_path), cert=str(cert_path), key=str(key_path))

    return Credentials(ca_path, issue(ROUTER_NAME), {name: issue(name) for name in services})


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _builder(subject: x509.Name, issuer: x509.Name, public_key, now) -> x509.CertificateBuilder:
    return (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(issuer)
        .public_key(public_key)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))  # clocks of several hosts differ a little
        .not_valid_after(now + VALIDITY)
    )


def _key_usage(ca: bool) -> x509.KeyUsage:
    return x509.KeyUsage(
        digital_signature=True, content_commitment=False, key_encipherment=False, data_encipherment=False,
        key_agreement=not ca, key_cert_sign=ca, crl_sign=ca, encipher_only=False, decipher_only=False,
    )  # fmt: skip


def _san(host: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def access_control(graph: Graph, run_id: str) -> dict:
    """The router's ``access_control`` block for this run: default deny, each service's rights from the graph."""
    rules, subjects, policies = [], [], []

    def allow(rule_id: str, flows: list[str], messages: list[str], keys: list[str]) -> str:
        rules.append({"id": rule_id, "permission": "allow", "flows": flows, "messages": messages,
                      "key_exprs": keys})  # fmt: skip
        return rule_id

    for name, spec in graph.services.items():
        inputs = [topic_key(run_id, i.publisher, i.topic) for i in spec.subscribes]
        if spec.clock is not None:
            inputs.append(topic_key(run_id, spec.clock.publisher, spec.clock.topic))
        own = [topic_key(run_id, name, t) for t in spec.publishes]
        stats = [stats_key(run_id, name)]
        granted = [
            allow(f"{name}-put", ["ingress"], ["put"], own),
            # A publisher sends only where it knows of a subscriber, so it must be told of its topics' readers,
            # the recorder's capture/<run>/** among them (who listens, never what is said).
            allow(f"{name}-readers", ["egress"], ["declare_subscriber"], [f"capture/{run_id}/**"]),
            allow(f"{name}-token", ["ingress"], ["liveliness_token"], [alive_key(run_id, name)]),
            allow(f"{name}-stats", ["ingress"], ["declare_queryable", "reply"], stats),
            allow(f"{name}-stats-query", ["egress"], ["query"], stats),
        ]
        if inputs:
            granted.append(allow(f"{name}-inputs", ["ingress"], ["declare_subscriber"], inputs))
            granted.append(allow(f"{name}-inputs-data", ["egress"], ["put"], inputs))
        world_stats = [stats_key(run_id, graph.publisher_of("clock"))]
        if name != graph.publisher_of("clock"):  # a restarted lockstep service asks the world its tick (rejoin)
            granted.append(allow(f"{name}-world-tick", ["ingress"], ["query"], world_stats))
            granted.append(allow(f"{name}-world-tick-reply", ["egress"], ["reply"], world_stats))
        if name == graph.publisher_of("clock"):  # the world waits for every service's token before tick 0
            alive = [alive_pattern(run_id)]
            granted.append(allow(f"{name}-liveliness", ["ingress"],
                                 ["liveliness_query", "declare_liveliness_subscriber"], alive))  # fmt: skip
            granted.append(allow(f"{name}-liveliness-replies", ["egress"], ["reply", "liveliness_token"], alive))
        subjects.append({"id": name, "cert_common_names": [name]})
        policies.append({"id": name, "rules": granted, "subjects": [name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}  # fmt: skip
