"""A process's TLS identity on Zenoh: its certificate, its key and the swarm's CA, checked before use.

Zenoh reports every refused TLS handshake -- no certificate, an expired one, one from another CA --
as a bare connect timeout. So the session opener (:mod:`zswarm.protocol.zenoh_session`) checks the
files first with :func:`check_identity` and says what is wrong in one line; a refusal it cannot see
from here (the router trusts another CA, the router's access control) is named as the likely cause
when the session then fails to open.

A directory made by ``zswarm certs`` (:mod:`zswarm.deploy.certs.make`) holds ``<identity>.pem`` and
``<identity>-key.pem`` per identity and ``ca.pem``.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import ec, padding, rsa
from cryptography.hazmat.primitives.asymmetric.types import PublicKeyTypes
from cryptography.x509.oid import NameOID

from zswarm.errors import ZswarmError


class IdentityError(ZswarmError, ValueError):
    """A TLS identity's files are missing, unreadable, expired, not yet valid or from another CA."""


def cert_path(directory: Path, identity: str) -> Path:
    return directory / f"{identity}.pem"


def key_path(directory: Path, identity: str) -> Path:
    return directory / f"{identity}-key.pem"


def load_certificate(path: Path) -> x509.Certificate:
    try:
        return x509.load_pem_x509_certificate(path.read_bytes())
    except OSError as err:
        raise IdentityError(f"{path}: cannot read the certificate: {err.strerror or err}") from err
    except ValueError as err:
        raise IdentityError(f"{path}: not a PEM certificate: {err}") from err


def _public_der(key: PublicKeyTypes) -> bytes:
    """A public key as DER (SubjectPublicKeyInfo): equal for the same key whatever its type."""
    return key.public_bytes(serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo)


def verify_signed_by(cert: x509.Certificate, ca: x509.Certificate) -> None:
    """Raise ValueError unless ``ca``'s key signed ``cert``."""
    if cert.issuer != ca.subject:
        raise ValueError(f"issued by {cert.issuer.rfc4514_string()}, not by {ca.subject.rfc4514_string()}")
    key = ca.public_key()
    if not isinstance(key, ec.EllipticCurvePublicKey | rsa.RSAPublicKey):
        raise ValueError(f"a CA key of type {type(key).__name__} is not supported")
    algorithm = cert.signature_hash_algorithm
    if algorithm is None:  # (an Ed25519 or Ed448 signature, which neither of these keys makes)
        raise ValueError("the signature names no hash algorithm")
    try:
        if isinstance(key, ec.EllipticCurvePublicKey):
            key.verify(cert.signature, cert.tbs_certificate_bytes, ec.ECDSA(algorithm))
        else:
            key.verify(cert.signature, cert.tbs_certificate_bytes, padding.PKCS1v15(), algorithm)
    except InvalidSignature as err:
        raise ValueError(f"the signature does not verify with {ca.subject.rfc4514_string()}'s key "
                         "(another CA of the same name?)") from err


def common_name(cert: x509.Certificate) -> str:
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(names[0].value) if names else ""


@dataclass(frozen=True)
class TlsIdentity:
    """The files of one identity (the router's access control keys on its certificate's common name)."""

    ca: Path
    cert: Path
    key: Path

    @classmethod
    def in_directory(cls, directory: Path, identity: str) -> TlsIdentity:
        return cls(directory / "ca.pem", cert_path(directory, identity), key_path(directory, identity))


def check_identity(tls: TlsIdentity, now: dt.datetime | None = None) -> str:
    """The identity's common name, after checking its files (:class:`IdentityError` names what is wrong)."""
    now = dt.datetime.now(dt.UTC) if now is None else now
    for what, path in (("CA certificate", tls.ca), ("certificate", tls.cert), ("private key", tls.key)):
        if not path.is_file():
            raise IdentityError(f"{path}: no such {what} (make a swarm's with zswarm certs DIR --swarm NAME "
                                "--robots N, or run --insecure)")
    ca, cert = load_certificate(tls.ca), load_certificate(tls.cert)
    name = common_name(cert)
    for label, c, path in (("CA certificate", ca, tls.ca), (f"certificate of {name!r}", cert, tls.cert)):
        if now > c.not_valid_after_utc:
            raise IdentityError(f"{path}: the {label} expired on {c.not_valid_after_utc:%Y-%m-%d %H:%M} UTC")
        if now < c.not_valid_before_utc:
            raise IdentityError(f"{path}: the {label} is not valid before "
                                f"{c.not_valid_before_utc:%Y-%m-%d %H:%M} UTC (is this machine's clock right?)")
    try:
        verify_signed_by(cert, ca)
    except ValueError as err:
        raise IdentityError(f"{tls.cert}: not signed by the CA {tls.ca}: {err}") from err
    try:
        key = serialization.load_pem_private_key(tls.key.read_bytes(), password=None)
    except (OSError, ValueError, TypeError) as err:
        raise IdentityError(f"{tls.key}: cannot read the private key: {err}") from err
    if _public_der(key.public_key()) != _public_der(cert.public_key()):
        raise IdentityError(f"{tls.key}: the private key does not belong to the certificate {tls.cert}")
    return name
