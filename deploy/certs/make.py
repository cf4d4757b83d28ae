"""``zswarm certs``: a certificate authority per swarm and a certificate for each identity (``cryptography``).

A swarm's directory holds::

    ca.pem, ca-key.pem                  the swarm's CA (its key never leaves this directory)
    router.pem, router-key.pem          the router (names: localhost, 127.0.0.1, router, and any given)
    world.pem, world-key.pem            the world (the robots' localisation)
    operator.pem, operator-key.pem      the mission and the launcher
    recorder.pem, recorder-key.pem      read-only recorders and viewers
    robot-<id>.pem, robot-<id>-key.pem  agent <id>
    router.json5                        the router's Zenoh config: mutual TLS and the access control

Every identity is its certificate's common name, which the router's access control keys on
(:mod:`zswarm.protocol.access`). Keys are ECDSA P-256, written 0600 in a 0700 directory. Running it
again keeps every identity that is still good (signed by this CA, valid for at least ``RENEW_BEFORE``,
and for the router: covering every name asked for) and adds what is missing; ``rotate`` issues every
identity anew under the same CA.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import ipaddress
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from zswarm.protocol.access import ROLES, access_control, flood_limits, robot_identity
from zswarm.protocol.identity import cert_path, key_path, load_certificate, verify_signed_by
from zswarm.protocol.keys import KeySpace

CA_LIFETIME = dt.timedelta(days=3650)
LIFETIME = dt.timedelta(days=365)
RENEW_BEFORE = dt.timedelta(days=30)  # an identity expiring sooner is issued anew
ROUTER_NAMES = ("localhost", "127.0.0.1", "router")


@dataclass(frozen=True)
class Issued:
    """What a run of :func:`make_certs` did."""

    directory: Path
    created: tuple[str, ...]  # identities issued now
    kept: tuple[str, ...]  # identities that were still good


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def _write_private(path: Path, data: bytes) -> None:
    """Write a private key readable by its owner only (0600 from the start: never briefly world-readable)."""
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def _write_public(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _name(common_name: str, swarm: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, f"zswarm {swarm}"),
                      x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _san(names: Iterable[str]) -> x509.SubjectAlternativeName:
    entries: list[x509.GeneralName] = []
    for n in names:
        try:
            entries.append(x509.IPAddress(ipaddress.ip_address(n)))
        except ValueError:
            entries.append(x509.DNSName(n))
    return x509.SubjectAlternativeName(entries)


def load_ca(directory: Path, swarm: str) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey, bool]:
    """The directory's CA, made if absent (True: made now)."""
    cert_file, key_file = cert_path(directory, "ca"), key_path(directory, "ca")
    if cert_file.exists() and key_file.exists():
        key = serialization.load_pem_private_key(key_file.read_bytes(), password=None)
        if not isinstance(key, ec.EllipticCurvePrivateKey):
            raise ValueError(f"{key_file}: not an ECDSA key (made by zswarm certs?)")
        return load_certificate(cert_file), key, False
    key = ec.generate_private_key(ec.SECP256R1())
    now = _now()
    name = _name(f"zswarm {swarm} CA", swarm)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + CA_LIFETIME)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))
    _write_private(key_file, _key_pem(key))
    _write_public(cert_file, cert.public_bytes(serialization.Encoding.PEM))
    return cert, key, True


def issue(directory: Path, identity: str, ca: x509.Certificate, ca_key: ec.EllipticCurvePrivateKey, swarm: str,
          names: Sequence[str] = (), lifetime: dt.timedelta = LIFETIME, start: dt.datetime | None = None) -> None:
    """Write ``identity``'s key and certificate, signed by the CA. ``names``: the subject alternative names
    a client checks when it connects (the router's); every identity may also authenticate as a client."""
    key = ec.generate_private_key(ec.SECP256R1())
    start = _now() if start is None else start
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH] + ([ExtendedKeyUsageOID.SERVER_AUTH] if names else [])
    builder = (x509.CertificateBuilder().subject_name(_name(identity, swarm)).issuer_name(ca.subject)
               .public_key(key.public_key()).serial_number(x509.random_serial_number())
               .not_valid_before(start - dt.timedelta(minutes=5)).not_valid_after(start + lifetime)
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
               .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                            data_encipherment=False, key_agreement=False, key_cert_sign=False,
                                            crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
               .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
               # (the key that signs: the CA certificate's own)
               .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
               .add_extension(_san(names or [identity]), critical=False))
    cert = builder.sign(ca_key, hashes.SHA256())
    _write_private(key_path(directory, identity), _key_pem(key))
    _write_public(cert_path(directory, identity), cert.public_bytes(serialization.Encoding.PEM))


def _still_good(directory: Path, identity: str, ca: x509.Certificate, names: Sequence[str]) -> bool:
    cert_file, key_file = cert_path(directory, identity), key_path(directory, identity)
    if not (cert_file.exists() and key_file.exists()):
        return False
    try:
        cert = load_certificate(cert_file)
        verify_signed_by(cert, ca)
    except (ValueError, OSError):
        return False
    if cert.not_valid_after_utc - _now() < RENEW_BEFORE:
        return False
    if names:
        have = {str(n.value) for n in cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value}
        return set(names) <= have
    return True


def identities(n_robots: int) -> list[str]:
    return [*ROLES, *(robot_identity(i) for i in range(1, n_robots + 1))]


def make_certs(directory: Path, swarm: str, n_robots: int, router_names: Sequence[str] = (),
               rotate: bool = False) -> Issued:
    """The swarm's CA and every identity for ``n_robots`` robots in ``directory`` (module docstring)."""
    if n_robots < 1:
        raise ValueError(f"--robots must be >= 1, got {n_robots}")
    directory.mkdir(parents=True, exist_ok=True)
    directory.chmod(0o700)
    ca, ca_key, new_ca = load_ca(directory, swarm)
    names = list(dict.fromkeys([*ROUTER_NAMES, *router_names]))
    created, kept = [], []
    for identity in identities(n_robots):
        sans = names if identity == "router" else []
        if not (rotate or new_ca) and _still_good(directory, identity, ca, sans):
            kept.append(identity)
            continue
        issue(directory, identity, ca, ca_key, swarm, sans)
        created.append(identity)
    return Issued(directory, tuple(created), tuple(kept))


def router_config(directory: Path, swarm: str, n_robots: int, listen: Sequence[str],
                  ros_domain: int = 0) -> dict[str, Any]:
    """The router's Zenoh config: listening on ``listen`` with mutual TLS as ``router``, the swarm's access
    control and flood limits (what ``zswarm router --zenoh-certs DIR --swarm S --robots N`` builds)."""
    d = directory.resolve()
    tls = {"root_ca_certificate": str(d / "ca.pem"), "listen_certificate": str(cert_path(d, "router")),
           "listen_private_key": str(key_path(d, "router")), "connect_certificate": str(cert_path(d, "router")),
           "connect_private_key": str(key_path(d, "router")), "enable_mtls": True, "close_link_on_expiration": True}
    keys = KeySpace(swarm)
    return {"mode": "router", "listen": {"endpoints": list(listen)},
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            "transport": {"link": {"tls": tls}},
            "access_control": access_control(keys, n_robots, ros_domain), **flood_limits(keys)}


def write_router_config(directory: Path, swarm: str, n_robots: int, listen: Sequence[str]) -> Path:
    path = directory / "router.json5"
    text = json.dumps(router_config(directory, swarm, n_robots, listen), indent=2)
    _write_public(path, (f"// zswarm router for swarm {swarm!r}, {n_robots} robots, written by zswarm certs:\n"
                         f"// zswarm router --zenoh-config {path}\n{text}\n").encode())
    return path


def ros2_session_config(endpoint: str, certs: Path | None) -> dict[str, Any]:
    """A ROS 2 node's Zenoh session config (rmw_zenoh reads it from ``ZENOH_SESSION_CONFIG_URI``): a client of the
    swarm's router at ``endpoint``, as identity ``ros2`` with the certificates in ``certs`` (None: plain TCP).
    Client mode: every sample goes through the router, whose access control applies (a peer would open links
    to other peers that bypass it)."""
    conf: dict[str, Any] = {"mode": "client", "connect": {"endpoints": [endpoint]},
                            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}
    if certs is not None:
        d = certs.resolve()
        conf["transport"] = {"link": {"tls": {
            "root_ca_certificate": str(d / "ca.pem"), "connect_certificate": str(cert_path(d, "ros2")),
            "connect_private_key": str(key_path(d, "ros2")), "enable_mtls": True}}}
    return conf


def write_ros2_session_config(path: Path, endpoint: str, certs: Path | None) -> Path:
    text = json.dumps(ros2_session_config(endpoint, certs), indent=2)
    _write_public(path, (f"// a ROS 2 node (rmw_zenoh) joining the swarm's router at {endpoint}, written by zswarm:\n"
                         f"// export ZENOH_SESSION_CONFIG_URI={path.resolve()}\n{text}\n").encode())
    return path


def cache_directory(env: Mapping[str, str] | None = None) -> Path:
    """Where ``zswarm launch`` keeps the certificates it makes for its runs (reused from run to run):
    ``$ZSWARM_CERTS_CACHE``, else ``$XDG_CACHE_HOME/zswarm/launch-certs`` (``~/.cache`` by default)."""
    env = os.environ if env is None else env
    if env.get("ZSWARM_CERTS_CACHE"):
        return Path(env["ZSWARM_CERTS_CACHE"])
    base = Path(env["XDG_CACHE_HOME"]) if env.get("XDG_CACHE_HOME") else Path.home() / ".cache"
    return base / "zswarm" / "launch-certs"


def launch_certs(n_robots: int, router_names: Sequence[str] = (), directory: Path | None = None) -> Path:
    """The certificates of a launch with ``n_robots`` robots, made or completed in the cache (one launch at a
    time: a lock file), every identity signed by the cache's own CA."""
    directory = cache_directory() if directory is None else directory
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        make_certs(directory, "launch", n_robots, router_names)
    return directory
