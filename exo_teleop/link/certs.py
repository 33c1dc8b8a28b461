"""Certificates of a teleoperation deployment: one CA, one certificate per role.

A role certificate's common name is the role the router's access-control list and the peers
know (`leader`, `follower`, `router`, or a configured name); its subjectAltName carries the
addresses or DNS names it is reached at. Keys are Ed25519: the same key signs the TLS
handshake and every message the link sends (link/signing.py). Private keys are written 0600.

`check_role_certificate` is what a link runs before it opens anything: missing, unreadable,
expired, not yet valid, from another CA or for another role -> CertError, one line that names
the file and what is wrong.
"""

import datetime
import functools
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ed25519
from cryptography.x509.oid import NameOID

CA_NAME = 'exo-teleop-ca'
ROLES = ('leader', 'follower', 'router')
CA_DAYS = 3650
ROLE_DAYS = 365


class CertError(ValueError):
    """A certificate or key that cannot be used: the message names the file."""


@dataclass(frozen=True)
class Identity:
    """What a verified certificate says."""

    common_name: str
    not_after: datetime.datetime
    fingerprint: bytes  # SHA-256 of the DER certificate
    public_key: ed25519.Ed25519PublicKey

    @functools.cached_property
    def not_after_ns(self) -> int:
        """The end of validity [unix ns] (checked on every sample the link takes)."""
        return int(self.not_after.timestamp() * 1e9)

    def days_left(self, now: datetime.datetime | None = None) -> float:
        now = now or datetime.datetime.now(datetime.timezone.utc)
        return (self.not_after - now).total_seconds() / 86400.0


def _now() -> datetime.datetime:
    return datetime.datetime.now(datetime.timezone.utc)


def _write_key(path: Path, key: ed25519.Ed25519PrivateKey) -> None:
    """PKCS#8 PEM, created 0600 (never world-readable, not even for an instant)."""
    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, 'wb') as f:
        f.write(data)
    os.chmod(path, 0o600)


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def make_ca(out_dir: Path, days: int = CA_DAYS, name: str = CA_NAME) -> tuple[Path, Path]:
    """ca.pem and ca.key in out_dir (refuses to overwrite a CA key)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    key_path, cert_path = out_dir / 'ca.key', out_dir / 'ca.pem'
    if key_path.exists():
        raise CertError(f'{key_path}: a CA key already exists (remove it to make a new CA)')
    key = ed25519.Ed25519PrivateKey.generate()
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    now = _now()
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(
                digital_signature=False, content_commitment=False, key_encipherment=False,
                data_encipherment=False, key_agreement=False, key_cert_sign=True,
                crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .sign(key, None))
    _write_key(key_path, key)
    _write_cert(cert_path, cert)
    return cert_path, key_path


def _san(hosts: list[str]) -> x509.SubjectAlternativeName:
    names = []
    for host in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(names)


def make_role(ca_dir: Path, out_dir: Path, role: str, name: str | None = None,
              hosts: list[str] | None = None, days: int = ROLE_DAYS,
              not_before: datetime.datetime | None = None) -> tuple[Path, Path]:
    """NAME.pem and NAME.key (NAME = the common name, default the role), signed by the CA in
    ca_dir. `hosts`: the subjectAltName entries (an IP address or a DNS name each)."""
    common_name = name or role
    ca_cert = load_certificate(ca_dir / 'ca.pem')
    ca_key = _load_key(ca_dir / 'ca.key')
    key = ed25519.Ed25519PrivateKey.generate()
    start = not_before or _now() - datetime.timedelta(minutes=5)
    builder = (x509.CertificateBuilder()
               .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name),
                                        x509.NameAttribute(NameOID.ORGANIZATIONAL_UNIT_NAME,
                                                           role)]))
               .issuer_name(ca_cert.subject).public_key(key.public_key())
               .serial_number(x509.random_serial_number())
               .not_valid_before(start).not_valid_after(start + datetime.timedelta(days=days))
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
               .add_extension(x509.ExtendedKeyUsage([x509.oid.ExtendedKeyUsageOID.SERVER_AUTH,
                                                     x509.oid.ExtendedKeyUsageOID.CLIENT_AUTH]),
                              critical=False))
    builder = builder.add_extension(_san(hosts or ['localhost', '127.0.0.1']), critical=False)
    cert = builder.sign(ca_key, None)
    out_dir.mkdir(parents=True, exist_ok=True)
    key_path, cert_path = out_dir / f'{common_name}.key', out_dir / f'{common_name}.pem'
    _write_key(key_path, key)
    _write_cert(cert_path, cert)
    return cert_path, key_path


# -- reading and checking --------------------------------------------------------------------
def _read(path: Path, what: str) -> bytes:
    """The file's bytes; CertError '<path>: <what> file missing' (or unreadable)."""
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise CertError(f'{path}: {what} file missing') from None
    except OSError as err:
        raise CertError(f'{path}: cannot read the {what} ({err.strerror})') from None


def load_certificate(path: Path) -> x509.Certificate:
    data = _read(path, 'certificate')
    try:
        return x509.load_pem_x509_certificate(data)
    except ValueError:
        raise CertError(f'{path}: not a PEM certificate') from None


def _load_key(path: Path) -> ed25519.Ed25519PrivateKey:
    data = _read(path, 'private key')
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError):
        raise CertError(f'{path}: not an unencrypted PEM private key') from None
    if not isinstance(key, ed25519.Ed25519PrivateKey):
        raise CertError(f'{path}: the key is not Ed25519 (make it with exo-teleop link certs)')
    return key


def common_name(cert: x509.Certificate) -> str:
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(names[0].value) if names else ''


def fingerprint(cert: x509.Certificate) -> bytes:
    return cert.fingerprint(hashes.SHA256())


def verify_certificate(cert: x509.Certificate, ca: x509.Certificate, label: str,
                       expected_name: str | None = None,
                       now: datetime.datetime | None = None) -> Identity:
    """The identity of cert, checked: signed by ca, valid now, CN = expected_name (when
    given), an Ed25519 key. CertError naming `label` otherwise."""
    now = now or _now()
    try:
        ca.public_key().verify(cert.signature, cert.tbs_certificate_bytes)
    except (InvalidSignature, TypeError, ValueError):
        raise CertError(f'{label}: not signed by the configured CA '
                        f'({common_name(ca)!r}): from another CA') from None
    if now > cert.not_valid_after_utc:
        raise CertError(f'{label}: expired on {cert.not_valid_after_utc:%Y-%m-%d %H:%M} UTC')
    if now < cert.not_valid_before_utc:
        raise CertError(f'{label}: not valid before {cert.not_valid_before_utc:%Y-%m-%d %H:%M}'
                        ' UTC (check this host\'s clock)')
    name = common_name(cert)
    if expected_name is not None and name != expected_name:
        raise CertError(f'{label}: issued to {name!r}, expected {expected_name!r} '
                        '(a certificate for another role)')
    key = cert.public_key()
    if not isinstance(key, ed25519.Ed25519PublicKey):
        raise CertError(f'{label}: the key is not Ed25519 (make it with exo-teleop link certs)')
    return Identity(name, cert.not_valid_after_utc, fingerprint(cert), key)


def check_role_certificate(ca_path: Path, cert_path: Path, key_path: Path,
                           expected_name: str) -> tuple[Identity, ed25519.Ed25519PrivateKey]:
    """A link's own identity and signing key, every check of the module docstring done."""
    ca = load_certificate(ca_path)
    if now_after(ca):
        raise CertError(f'{ca_path}: the CA certificate expired on '
                        f'{ca.not_valid_after_utc:%Y-%m-%d} UTC')
    identity = verify_certificate(load_certificate(cert_path), ca, str(cert_path),
                                  expected_name)
    key = _load_key(key_path)
    if key.public_key().public_bytes_raw() != identity.public_key.public_bytes_raw():
        raise CertError(f'{key_path}: this private key does not belong to {cert_path}')
    return identity, key


def now_after(cert: x509.Certificate) -> bool:
    return _now() > cert.not_valid_after_utc
