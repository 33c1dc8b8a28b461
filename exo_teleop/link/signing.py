"""End-to-end authentication of the teleoperation link (pure: bytes in, bytes out).

A router forwards every message, so mutual TLS alone lets a misconfigured or compromised
router forge any of them. Each link process therefore authenticates what it sends with the
key of its own role certificate, and checks what it receives against the certificate of the
peer it expects. The payload stays the plain CDR a standard zenoh-bridge-ros2dds expects; the
proof travels in the sample's attachment, in one of two forms:

    signed: MAGIC_SIGNED (4) | boot (8) | seq (u64 LE) | stamp (i64 LE, unix ns) |
            key id (8: the first bytes of the signer certificate's SHA-256) |
            Ed25519 signature (64) over MAGIC | key expression | 0x00 | the header | payload
    MAC'd:  MAGIC_MAC (4) | boot | seq | stamp | key id | the receiver's boot (8) |
            HMAC-SHA256 tag, first 16 bytes, over the same bytes (with the receiver's boot)

Each link process has a random boot id and an ephemeral X25519 key. Its identity, put on
`teleop/<side>/link/identity` every IDENTITY_EVERY_S, is its certificate (DER) and that X25519
public key, signed as above with the certificate's Ed25519 key. Once both ends have checked
each other's identity, each direction has a key only the two certified ends can derive,
HKDF-SHA256(X25519(own, peer), info = both fingerprints and boots, the direction), and the
samples carry its MAC (2 us to check, against 120 us for an Ed25519 signature); until then,
and for the identity itself, they are signed.

A receiver accepts a sample only when its proof verifies with a key of a certificate it
checked (the CA's signature, validity, the expected common name: link/certs.py), its stamp is
within `max_age_s` of the receiver's clock (both hosts keep UTC, e.g. NTP), and its sequence
number is above every one seen before from that sender and boot on that key expression. (A
sender numbers all its samples in one sequence; the receiver compares per key expression,
because samples of different keys may be taken in another order, e.g. from one ring per key;
the proof covers the key expression, so a sample cannot be moved to another key.) Every
refusal is counted under its reason (REASONS).
"""

import hmac
import os
import struct
from collections import OrderedDict
from dataclasses import dataclass

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ed25519, x25519
from cryptography.hazmat.primitives.kdf.hkdf import HKDF

from . import certs

MAGIC_SIGNED, MAGIC_MAC = b'EXS1', b'EXM1'
HEADER = struct.Struct('<4s8sQq8s')  # magic, boot, seq, stamp ns, key id
SIGNED_BYTES = HEADER.size + 64  # 100
MAC_BYTES = HEADER.size + 8 + 16  # 60
HKDF_INFO = b'exo-teleop link mac v1'
IDENTITY_EVERY_S = 0.5
MAX_AGE_S = 1.0
MAX_BOOTS = 16  # boots remembered per sender (replays from an earlier boot stay refused)

# why a sample was refused; each is a counter on /diagnostics
REASONS = ('unsigned',        # no attachment, or not one of ours
           'unknown_signer',  # from a key (or a boot) no checked identity holds
           'foreign',         # from a certificate that failed its check (CA, role, date)
           'bad_signature',   # the signature or MAC does not verify (forged or altered)
           'stale',           # stamped more than max_age_s from this host's clock, or MAC'd
                              # for an earlier boot of this process
           'replayed',        # a sequence number not above the last one of its sender
           'identity')        # a peer certificate refused (counted once per certificate)


def key_id(fingerprint: bytes) -> bytes:
    return fingerprint[:8]


def _proof_bytes(header: bytes, key_expr: str, payload: bytes) -> bytes:
    return b''.join((header[:4], key_expr.encode(), b'\0', header[4:], payload))


def _mac(key: bytes, header: bytes, key_expr: str, payload: bytes) -> bytes:
    """HMAC-SHA256 of the proof bytes, first 16 bytes (hmac.digest: OpenSSL's one-shot)."""
    return hmac.digest(key, _proof_bytes(header, key_expr, payload), 'sha256')[:16]


@dataclass
class Peer:
    """A checked identity of the peer, for one of its boots."""

    identity: certs.Identity
    boot: bytes
    x25519_public: bytes
    send_key: bytes  # this end -> that boot of the peer
    receive_key: bytes  # that boot of the peer -> this end


class Channel:
    """This end's proofs and the peer's checks (module docstring)."""

    def __init__(self, key: ed25519.Ed25519PrivateKey, fingerprint: bytes, ca: x509.Certificate,
                 peer_name: str, max_age_s: float = MAX_AGE_S, boot: bytes | None = None,
                 certificate_der: bytes = b''):
        self.key, self.fingerprint, self.key_id = key, fingerprint, key_id(fingerprint)
        self.boot = boot or os.urandom(8)
        self.ca, self.peer_name = ca, peer_name
        self.max_age_ns = int(max_age_s * 1e9)
        self.certificate_der = certificate_der
        self._x25519 = x25519.X25519PrivateKey.generate()
        self.seq = 0
        self.peers: dict[tuple[bytes, bytes], Peer] = {}  # (key id, boot) -> the peer then
        self.newest: Peer | None = None  # the boot this end sends to
        self.refused_ids: set[bytes] = set()
        # key id -> boot -> key expression -> last seq
        self.last_seq: dict[bytes, OrderedDict] = {}
        self.counts = dict.fromkeys(REASONS, 0)

    # -- sending -----------------------------------------------------------------------------
    def identity_payload(self) -> bytes:
        """This end's certificate (DER) and its X25519 public key."""
        x_public = self._x25519.public_key().public_bytes(serialization.Encoding.Raw,
                                                          serialization.PublicFormat.Raw)
        return struct.pack('<H', len(self.certificate_der)) + self.certificate_der + x_public

    def attachment(self, key_expr: str, payload: bytes, stamp_ns: int,
                   sign: bool = False) -> bytes:
        """The proof for payload on key_expr: MAC'd for the peer's newest boot once known,
        else (or with sign) signed."""
        self.seq += 1
        peer = None if sign else self.newest
        magic = MAGIC_SIGNED if peer is None else MAGIC_MAC
        header = HEADER.pack(magic, self.boot, self.seq, stamp_ns, self.key_id)
        if peer is None:
            return header + self.key.sign(_proof_bytes(header, key_expr, payload))
        header += peer.boot
        return header + _mac(peer.send_key, header, key_expr, payload)

    # -- receiving ---------------------------------------------------------------------------
    def offer_identity(self, key_expr: str, payload: bytes, attachment: bytes | None,
                       now_ns: int) -> str | None:
        """Check a peer's identity sample; keep it when it is the expected peer's. Returns
        why it was refused (one line), or None."""
        try:
            (length,) = struct.unpack_from('<H', payload)
            der, x_public = payload[2:2 + length], payload[2 + length:]
            cert = x509.load_der_x509_certificate(der)
            if len(x_public) != 32:
                raise ValueError
        except (struct.error, ValueError):
            self.counts['identity'] += 1
            return 'an identity that is not a certificate and a key'
        fingerprint = certs.fingerprint(cert)
        kid = key_id(fingerprint)
        try:
            identity = certs.verify_certificate(cert, self.ca, 'peer certificate',
                                                self.peer_name, _utc(now_ns))
        except certs.CertError as err:
            if kid not in self.refused_ids:
                self.counts['identity'] += 1
                self.refused_ids.add(kid)
            return str(err)
        if attachment is None or len(attachment) != SIGNED_BYTES or \
                attachment[:4] != MAGIC_SIGNED:
            self.counts['unsigned'] += 1
            return 'an identity that is not signed'
        _, boot, seq, stamp_ns, att_kid = HEADER.unpack(attachment[:HEADER.size])
        if att_kid != kid:
            self.counts['bad_signature'] += 1
            return 'an identity signed by another key'
        reason = self._check_signed(identity, key_expr, payload, attachment, now_ns)
        if reason is not None:
            self.counts[reason] += 1
            return f'identity {reason}'
        if (kid, boot) not in self.peers:
            self.peers[(kid, boot)] = self._peer(identity, boot, x_public)
        self.newest = self.peers[(kid, boot)]
        return None

    def _peer(self, identity: certs.Identity, boot: bytes, x_public: bytes) -> Peer:
        shared = self._x25519.exchange(x25519.X25519PublicKey.from_public_bytes(x_public))

        def derive(sender_fp, sender_boot, receiver_fp, receiver_boot) -> bytes:
            info = HKDF_INFO + sender_fp + sender_boot + receiver_fp + receiver_boot
            return HKDF(hashes.SHA256(), 32, None, info).derive(shared)
        return Peer(identity, boot, x_public,
                    derive(self.fingerprint, self.boot, identity.fingerprint, boot),
                    derive(identity.fingerprint, boot, self.fingerprint, self.boot))

    @property
    def peer(self) -> certs.Identity | None:
        """The newest checked identity of the peer."""
        return self.newest.identity if self.newest is not None else None

    def check(self, key_expr: str, payload: bytes, attachment: bytes | None,
              now_ns: int) -> str | None:
        """None when the sample is accepted, else the reason it is refused (counted)."""
        reason = self._reason(key_expr, payload, attachment, now_ns)
        if reason is not None:
            self.counts[reason] += 1
        return reason

    def _reason(self, key_expr, payload, attachment, now_ns) -> str | None:
        if attachment is None or len(attachment) < HEADER.size:
            return 'unsigned'
        fields = HEADER.unpack_from(attachment)
        magic, boot, _, _, kid = fields
        if magic == MAGIC_SIGNED and len(attachment) == SIGNED_BYTES:
            identity = next((p.identity for (k, _), p in self.peers.items() if k == kid), None)
            if identity is None:
                return 'foreign' if kid in self.refused_ids else 'unknown_signer'
            return self._check_signed(identity, key_expr, payload, attachment, now_ns, fields)
        if magic == MAGIC_MAC and len(attachment) == MAC_BYTES:
            peer = self.peers.get((kid, boot))
            if peer is None:
                return 'foreign' if kid in self.refused_ids else 'unknown_signer'
            header = attachment[:HEADER.size + 8]
            if header[HEADER.size:] != self.boot:
                return 'stale'  # for an earlier boot of this process
            tag = _mac(peer.receive_key, header, key_expr, payload)
            if not hmac.compare_digest(tag, attachment[HEADER.size + 8:]):
                return 'bad_signature'
            return self._fresh(peer.identity, key_expr, fields, now_ns)
        return 'unsigned'

    def _check_signed(self, identity, key_expr, payload, attachment, now_ns,
                      fields=None) -> str | None:
        header = attachment[:HEADER.size]
        try:
            identity.public_key.verify(attachment[HEADER.size:],
                                       _proof_bytes(header, key_expr, payload))
        except InvalidSignature:
            return 'bad_signature'
        return self._fresh(identity, key_expr, fields or HEADER.unpack_from(attachment),
                           now_ns)

    def _fresh(self, identity, key_expr, fields, now_ns) -> str | None:
        """Stale (stamp, certificate expiry) or replayed (sequence, per key expression),
        else None (and the sequence number is taken). `fields`: the header, unpacked."""
        _, boot, seq, stamp_ns, kid = fields
        if abs(now_ns - stamp_ns) > self.max_age_ns:
            return 'stale'
        if now_ns > identity.not_after_ns:
            return 'foreign'  # the certificate expired while the link ran
        boots = self.last_seq.setdefault(kid, OrderedDict())
        seen = boots.setdefault(boot, {})
        if seq <= seen.get(key_expr, 0):
            return 'replayed'
        seen[key_expr] = seq
        boots.move_to_end(boot)
        while len(boots) > MAX_BOOTS:
            boots.popitem(last=False)
        return None


def _utc(now_ns: int):
    import datetime
    return datetime.datetime.fromtimestamp(now_ns / 1e9, datetime.timezone.utc)
