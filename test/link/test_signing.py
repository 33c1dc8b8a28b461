"""End-to-end signatures: the attachment's layout checked by hand (struct + the public key),
and every refusal reason produced by the case it names."""

import struct

import pytest
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization

from exo_teleop.link import certs, signing

KEY = 'teleop/follower/wrench'
CDR = b'\x00\x01\x00\x00' + bytes(range(40))  # an encapsulation header, then the body
T0 = 1_800_000_000 * 10**9  # [unix ns]


@pytest.fixture(scope='module')
def deployment(tmp_path_factory):
    d = tmp_path_factory.mktemp('pki')
    certs.make_ca(d)
    for name, role in (('follower', 'follower'), ('viewer', 'leader')):
        certs.make_role(d, d, role, name)
    return d


def signer_of(d, name, boot=b'B' * 8):
    identity, key = certs.check_role_certificate(d / 'ca.pem', d / f'{name}.pem',
                                                 d / f'{name}.key', name)
    return signing.Signer(key, identity.fingerprint, boot)


def der(d, name) -> bytes:
    return certs.load_certificate(d / f'{name}.pem').public_bytes(serialization.Encoding.DER)


def verifier_of(d, *known):
    v = signing.Verifier(certs.load_certificate(d / 'ca.pem'), 'follower', max_age_s=1.0)
    for name in known:
        v.offer_identity(der(d, name), T0)
    return v


def test_the_attachment_is_the_documented_layout_and_signature(deployment):
    s = signer_of(deployment, 'follower')
    att = s.attachment(KEY, CDR, T0)
    assert len(att) == 100
    magic, boot, seq, stamp, kid = struct.unpack('<4s8sQq8s', att[:36])
    cert = certs.load_certificate(deployment / 'follower.pem')
    assert (magic, boot, seq, stamp) == (b'EXS1', b'B' * 8, 1, T0)
    assert kid == certs.fingerprint(cert)[:8]
    signed = b'EXS1' + KEY.encode() + b'\0' + boot + struct.pack('<Qq', seq, stamp) + kid + CDR
    cert.public_key().verify(att[36:], signed)  # raises if not
    with pytest.raises(InvalidSignature):
        cert.public_key().verify(att[36:], signed + b'x')


def test_a_genuine_sample_is_accepted_once(deployment):
    s, v = signer_of(deployment, 'follower'), verifier_of(deployment, 'follower')
    att = s.attachment(KEY, CDR, T0)
    assert v.check(KEY, CDR, att, T0 + 5_000_000) is None
    assert v.check(KEY, CDR, att, T0 + 6_000_000) == 'replayed'
    assert v.check(KEY, CDR, s.attachment(KEY, CDR, T0), T0) is None  # the next one


def test_each_refusal_is_counted_under_its_reason(deployment):
    s, v = signer_of(deployment, 'follower'), verifier_of(deployment, 'follower')
    assert v.check(KEY, CDR, None, T0) == 'unsigned'
    assert v.check(KEY, CDR, b'garbage', T0) == 'unsigned'
    att = s.attachment(KEY, CDR, T0)
    altered = CDR[:-1] + b'\xff'
    assert v.check(KEY, altered, att, T0) == 'bad_signature'
    assert v.check('teleop/follower/other', CDR, att, T0) == 'bad_signature'
    old = s.attachment(KEY, CDR, T0 - 1_500_000_000)  # 1.5 s before the receiver's clock
    assert v.check(KEY, CDR, old, T0) == 'stale'
    assert v.check(KEY, CDR, s.attachment(KEY, CDR, T0 + 2 * 10**9), T0) == 'stale'  # future
    viewer = signer_of(deployment, 'viewer')
    assert v.check(KEY, CDR, viewer.attachment(KEY, CDR, T0), T0) == 'unknown_signer'
    # the viewer shows its CA-signed certificate: refused (another role), then 'foreign'
    error = v.offer_identity(der(deployment, 'viewer'), T0)
    assert "issued to 'viewer', expected 'follower'" in error
    assert v.check(KEY, CDR, viewer.attachment(KEY, CDR, T0), T0) == 'foreign'
    # the viewer's signature under the follower's key id: it does not verify
    forged = bytearray(viewer.attachment(KEY, CDR, T0))
    forged[28:36] = s.key_id
    assert v.check(KEY, CDR, bytes(forged), T0) == 'bad_signature'
    assert v.counts == {'unsigned': 2, 'unknown_signer': 1, 'foreign': 1,
                        'bad_signature': 3, 'stale': 2, 'replayed': 0, 'identity': 1}


def test_a_restarted_peer_is_accepted_and_its_old_samples_stay_refused(deployment):
    v = verifier_of(deployment, 'follower')
    first = signer_of(deployment, 'follower', b'1' * 8)
    samples = [first.attachment(KEY, CDR, T0) for _ in range(3)]
    assert [v.check(KEY, CDR, a, T0) for a in samples] == [None, None, None]
    second = signer_of(deployment, 'follower', b'2' * 8)  # seq starts at 1 again
    assert v.check(KEY, CDR, second.attachment(KEY, CDR, T0), T0) is None
    assert v.check(KEY, CDR, samples[1], T0) == 'replayed'
