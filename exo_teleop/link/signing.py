"""End-to-end signatures of the teleoperation link (pure: bytes in, bytes out).

A router forwards every message, so mutual TLS alone lets a misconfigured or compromised
router forge any of them. Each link process therefore signs what it sends with the Ed25519
key of its own role certificate, and checks what it receives against the certificate of the
peer it expects. The payload stays the plain CDR a standard zenoh-bridge-ros2dds expects; the
signature travels in the sample's attachment:

    ATTACHMENT = MAGIC (4) | boot id (8) | seq (u64 LE) | stamp (i64 LE, unix ns) |
                 key id (8: the first bytes of the signer certificate's SHA-256) |
                 Ed25519 signature (64)
    signed     = MAGIC | key expression (UTF-8) | 0x00 | boot id | seq | stamp | key id |
                 payload

The boot id is random per link process, so a restarted peer's sequence starts afresh. A
receiver accepts a sample only when its signature verifies with the key of a certificate it
checked (the CA's signature, validity, the expected common name: link/certs.py), its stamp
is within `max_age_s` of the receiver's clock (both hosts keep UTC, e.g. NTP), and its
sequence number is above every one seen before from that signer and boot. Every refusal is
counted under its reason (REASONS).

Certificates travel in-band: each link puts its own certificate (DER, signed as above) on
`<prefix>/link/identity` every IDENTITY_EVERY_S; the receiver checks it once and keeps the
key.
"""

import os
import struct
from collections import OrderedDict

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric import ed25519

from . import certs

MAGIC = b'EXS1'
HEADER = struct.Struct('<4s8sQq8s')  # magic, boot id, seq, stamp ns, key id
SIGNATURE_BYTES = 64
ATTACHMENT_BYTES = HEADER.size + SIGNATURE_BYTES  # 100
IDENTITY_EVERY_S = 0.5
MAX_AGE_S = 1.0
MAX_BOOTS = 16  # boots remembered per signer (replays from an earlier boot stay refused)

# why a sample was refused; each is a counter on /diagnostics
REASONS = ('unsigned',        # no attachment, or not one of ours
           'unknown_signer',  # signed by a key no checked certificate holds
           'foreign',         # signed by a certificate that failed its check (CA, role, date)
           'bad_signature',   # the signature does not verify (forged or altered)
           'stale',           # stamped more than max_age_s away from this host's clock
           'replayed')        # a sequence number not above the last one of its signer


def key_id(fingerprint: bytes) -> bytes:
    return fingerprint[:8]


def _signed_bytes(header: bytes, key_expr: str, payload: bytes) -> bytes:
    return b''.join((MAGIC, key_expr.encode(), b'\0', header[4:], payload))


class Signer:
    """Signs the samples one link process sends (one boot id, one increasing sequence)."""

    def __init__(self, key: ed25519.Ed25519PrivateKey, fingerprint: bytes,
                 boot_id: bytes | None = None):
        self.key = key
        self.key_id = key_id(fingerprint)
        self.boot_id = boot_id or os.urandom(8)
        self.seq = 0

    def attachment(self, key_expr: str, payload: bytes, stamp_ns: int) -> bytes:
        """The attachment for payload on key_expr, stamped stamp_ns [unix ns]."""
        self.seq += 1
        header = HEADER.pack(MAGIC, self.boot_id, self.seq, stamp_ns, self.key_id)
        return header + self.key.sign(_signed_bytes(header, key_expr, payload))


class Verifier:
    """Checks received samples (module docstring); `counts` holds the refusals by reason."""

    def __init__(self, ca: x509.Certificate, peer_name: str, max_age_s: float = MAX_AGE_S):
        self.ca = ca
        self.peer_name = peer_name
        self.max_age_ns = int(max_age_s * 1e9)
        self.keys: dict[bytes, certs.Identity] = {}  # key id -> checked peer identity
        self.refused_ids: dict[bytes, str] = {}  # key id -> why its certificate was refused
        self.last_seq: dict[bytes, OrderedDict] = {}  # key id -> boot id -> last seq
        self.counts = dict.fromkeys(REASONS, 0)
        self.counts['identity'] = 0  # peer certificates refused

    # -- certificates ------------------------------------------------------------------------
    def offer_identity(self, der: bytes, now_ns: int) -> str | None:
        """Check a peer's certificate (DER); keep its key if it is the expected peer's.
        Returns why it was refused (one line), or None."""
        try:
            cert = x509.load_der_x509_certificate(der)
        except ValueError:
            self.counts['identity'] += 1
            return 'an identity that is not a certificate'
        kid = key_id(certs.fingerprint(cert))
        if kid in self.keys:
            return None
        try:
            now = _utc(now_ns)
            identity = certs.verify_certificate(cert, self.ca, 'peer certificate',
                                                self.peer_name, now)
        except certs.CertError as err:
            if kid not in self.refused_ids:
                self.counts['identity'] += 1
            self.refused_ids[kid] = str(err)
            return str(err)
        self.keys[kid] = identity
        return None

    @property
    def peer(self) -> certs.Identity | None:
        """The newest checked identity of the peer."""
        return max(self.keys.values(), key=lambda i: i.not_after, default=None)

    # -- samples -----------------------------------------------------------------------------
    def check(self, key_expr: str, payload: bytes, attachment: bytes | None,
              now_ns: int) -> str | None:
        """None when the sample is accepted, else the reason it is refused (counted)."""
        reason = self._reason(key_expr, payload, attachment, now_ns)
        if reason is not None:
            self.counts[reason] += 1
        return reason

    def _reason(self, key_expr, payload, attachment, now_ns) -> str | None:
        if attachment is None or len(attachment) != ATTACHMENT_BYTES or \
                attachment[:4] != MAGIC:
            return 'unsigned'
        header = attachment[:HEADER.size]
        _, boot, seq, stamp_ns, kid = HEADER.unpack(header)
        identity = self.keys.get(kid)
        if identity is None:
            return 'foreign' if kid in self.refused_ids else 'unknown_signer'
        try:
            identity.public_key.verify(attachment[HEADER.size:],
                                       _signed_bytes(header, key_expr, payload))
        except InvalidSignature:
            return 'bad_signature'
        if abs(now_ns - stamp_ns) > self.max_age_ns:
            return 'stale'
        if now_ns > int(identity.not_after.timestamp() * 1e9):
            return 'foreign'  # the certificate expired while the link ran
        boots = self.last_seq.setdefault(kid, OrderedDict())
        if seq <= boots.get(boot, 0):
            return 'replayed'
        boots[boot] = seq
        boots.move_to_end(boot)
        while len(boots) > MAX_BOOTS:
            boots.popitem(last=False)
        return None


def _utc(now_ns: int):
    import datetime
    return datetime.datetime.fromtimestamp(now_ns / 1e9, datetime.timezone.utc)
