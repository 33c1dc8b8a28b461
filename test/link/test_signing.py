"""End-to-end proofs: the attachment's layout and its signature or MAC recomputed here by
hand (struct, the certificate's public key, X25519 + HKDF + HMAC from their definitions),
and every refusal reason produced by the case it names."""

import hashlib
import hmac
import struct

import pytest
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import x25519
from cryptography.hazmat.primitives.kdf.hkdf import HKDF

from exo_teleop.link import certs, signing

KEY = 'teleop/follower/wrench'
IDENTITY_KEY = 'teleop/follower/link/identity'
CDR = b'\x00\x01\x00\x00' + bytes(range(40))  # an encapsulation header, then the body
T0 = 1_800_000_000 * 10**9  # [unix ns]


@pytest.fixture(scope='module')
def pki(tmp_path_factory):
    d = tmp_path_factory.mktemp('pki')
    certs.make_ca(d)
    for name, role in (('leader', 'leader'), ('follower', 'follower'), ('viewer', 'leader')):
        certs.make_role(d, d, role, name)
    return d


def der(d, name) -> bytes:
    return certs.load_certificate(d / f'{name}.pem').public_bytes(serialization.Encoding.DER)


def channel(d, name, peer, boot=None):
    identity, key = certs.check_role_certificate(d / 'ca.pem', d / f'{name}.pem',
                                                 d / f'{name}.key', name)
    return signing.Channel(key, identity.fingerprint, certs.load_certificate(d / 'ca.pem'),
                           peer, max_age_s=1.0, boot=boot, certificate_der=der(d, name))


def introduce(a, b, key_a='teleop/leader/link/identity', key_b=IDENTITY_KEY, now=T0):
    """Each end's identity to the other (as the link puts them)."""
    payload = a.identity_payload()
    assert b.offer_identity(key_a, payload, a.attachment(key_a, payload, now, sign=True),
                            now) is None
    payload = b.identity_payload()
    assert a.offer_identity(key_b, payload, b.attachment(key_b, payload, now, sign=True),
                            now) is None


def test_a_signed_attachment_is_the_documented_layout(pki):
    follower = channel(pki, 'follower', 'leader', boot=b'B' * 8)
    att = follower.attachment(KEY, CDR, T0)  # no peer yet: signed
    assert len(att) == 100
    magic, boot, seq, stamp, kid = struct.unpack('<4s8sQq8s', att[:36])
    cert = certs.load_certificate(pki / 'follower.pem')
    assert (magic, boot, seq, stamp) == (b'EXS1', b'B' * 8, 1, T0)
    assert kid == certs.fingerprint(cert)[:8]
    signed = b'EXS1' + KEY.encode() + b'\0' + boot + struct.pack('<Qq', seq, stamp) + kid + CDR
    cert.public_key().verify(att[36:], signed)  # raises if not
    with pytest.raises(InvalidSignature):
        cert.public_key().verify(att[36:], signed + b'x')


def test_once_introduced_the_samples_carry_a_mac_of_the_agreed_key(pki):
    leader = channel(pki, 'leader', 'follower', boot=b'L' * 8)
    follower = channel(pki, 'follower', 'leader', boot=b'F' * 8)
    introduce(leader, follower)
    att = follower.attachment(KEY, CDR, T0)
    assert len(att) == 60 and att[:4] == b'EXM1' and att[36:44] == b'L' * 8
    # the key from its definition: X25519 of the two ephemeral keys, HKDF-SHA256 with both
    # fingerprints and boots (sender first), then HMAC-SHA256 cut to 16 bytes
    leader_x = leader.identity_payload()[-32:]
    shared = follower._x25519.exchange(x25519.X25519PublicKey.from_public_bytes(leader_x))
    fp = {n: certs.fingerprint(certs.load_certificate(pki / f'{n}.pem'))
          for n in ('leader', 'follower')}
    key = HKDF(hashes.SHA256(), 32, None, b'exo-teleop link mac v1' + fp['follower'] +
               b'F' * 8 + fp['leader'] + b'L' * 8).derive(shared)
    tag = hmac.new(key, b'EXM1' + KEY.encode() + b'\0' + att[4:44] + CDR,
                   hashlib.sha256).digest()[:16]
    assert att[44:] == tag
    assert leader.check(KEY, CDR, att, T0) is None


def test_a_genuine_sample_is_accepted_once(pki):
    leader, follower = channel(pki, 'leader', 'follower'), channel(pki, 'follower', 'leader')
    introduce(leader, follower)
    for sign in (True, False):
        att = follower.attachment(KEY, CDR, T0, sign=sign)
        assert leader.check(KEY, CDR, att, T0 + 5_000_000) is None
        assert leader.check(KEY, CDR, att, T0 + 6_000_000) == 'replayed'


def test_the_sequence_is_checked_per_key_so_keys_may_be_taken_in_any_order(pki):
    """One sequence per sender, compared per key expression: a polled end takes each key's
    ring in turn, so a later identity may be checked before an earlier pose."""
    leader, follower = channel(pki, 'leader', 'follower'), channel(pki, 'follower', 'leader')
    introduce(leader, follower)
    pose_key, ping_key = 'teleop/leader/pose', 'teleop/leader/link/ping'
    poses = [leader.attachment(pose_key, CDR, T0) for _ in range(2)]  # seq n, n + 1
    ping = leader.attachment(ping_key, CDR, T0)  # seq n + 2
    assert follower.check(ping_key, CDR, ping, T0) is None
    assert [follower.check(pose_key, CDR, a, T0) for a in poses] == [None, None]
    assert follower.check(pose_key, CDR, poses[0], T0) == 'replayed'  # per key: still once
    assert follower.check(ping_key, CDR, ping, T0) == 'replayed'
    assert follower.check(ping_key, CDR, poses[1], T0) == 'bad_signature'  # not movable


def test_each_refusal_is_counted_under_its_reason(pki):
    leader, follower = channel(pki, 'leader', 'follower'), channel(pki, 'follower', 'leader')
    introduce(leader, follower)
    assert leader.check(KEY, CDR, None, T0) == 'unsigned'
    assert leader.check(KEY, CDR, b'garbage', T0) == 'unsigned'
    for sign in (True, False):
        att = follower.attachment(KEY, CDR, T0, sign=sign)
        assert leader.check(KEY, CDR[:-1] + b'\xff', att, T0) == 'bad_signature'
        assert leader.check('teleop/follower/other', CDR, att, T0) == 'bad_signature'
        old = follower.attachment(KEY, CDR, T0 - 1_500_000_000, sign=sign)  # 1.5 s ago
        assert leader.check(KEY, CDR, old, T0) == 'stale'
    viewer = channel(pki, 'viewer', 'follower')
    assert leader.check(KEY, CDR, viewer.attachment(KEY, CDR, T0), T0) == 'unknown_signer'
    # the viewer shows its CA-signed certificate: refused (another role), then 'foreign'
    payload = viewer.identity_payload()
    error = leader.offer_identity(IDENTITY_KEY, payload,
                                  viewer.attachment(IDENTITY_KEY, payload, T0, sign=True), T0)
    assert "issued to 'viewer', expected 'follower'" in error
    assert leader.check(KEY, CDR, viewer.attachment(KEY, CDR, T0), T0) == 'foreign'
    # the viewer's signature under the follower's key id: it does not verify
    forged = bytearray(viewer.attachment(KEY, CDR, T0))
    forged[28:36] = follower.key_id
    assert leader.check(KEY, CDR, bytes(forged), T0) == 'bad_signature'
    # the follower's certificate announced with another X25519 key by someone who cannot
    # sign for it (a router): refused
    fake = follower.identity_payload()[:-32] + bytes(32)
    att = bytearray(follower.attachment(IDENTITY_KEY, follower.identity_payload(), T0,
                                        sign=True))
    assert leader.offer_identity(IDENTITY_KEY, fake, bytes(att), T0) == \
        'identity bad_signature'
    assert leader.counts == {'unsigned': 2, 'unknown_signer': 1, 'foreign': 1,
                             'bad_signature': 6, 'stale': 2, 'replayed': 0, 'identity': 1}


def test_a_restarted_peer_is_accepted_and_its_old_samples_stay_refused(pki):
    leader = channel(pki, 'leader', 'follower', boot=b'L' * 8)
    first = channel(pki, 'follower', 'leader', boot=b'1' * 8)
    introduce(leader, first)
    samples = [first.attachment(KEY, CDR, T0) for _ in range(3)]
    assert [leader.check(KEY, CDR, a, T0) for a in samples] == [None, None, None]
    second = channel(pki, 'follower', 'leader', boot=b'2' * 8)  # seq starts at 1 again
    introduce(leader, second)
    assert leader.check(KEY, CDR, second.attachment(KEY, CDR, T0), T0) is None
    assert leader.check(KEY, CDR, samples[1], T0) == 'replayed'
    # and a restarted leader refuses what was MAC'd for its earlier boot
    new_leader = channel(pki, 'leader', 'follower', boot=b'M' * 8)
    introduce(new_leader, second)
    stale_for_it = first.attachment(KEY, CDR, T0)  # first still sends to boot L
    new_leader.peers.update(leader.peers)
    assert new_leader.check(KEY, CDR, stale_for_it, T0) == 'stale'
