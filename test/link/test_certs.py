"""Certificates: made with `cryptography`, checked here against openssl (an independent
verifier) and by the one-line errors a link gives for each way a certificate can be wrong."""

import datetime
import shutil
import stat
import subprocess

import pytest

from exo_teleop.link import certs


@pytest.fixture(scope='module')
def ca_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp('ca')
    certs.make_ca(d)
    for role in ('router', 'leader', 'follower'):
        certs.make_role(d, d, role, hosts=['10.0.0.1', 'robot.example.org'])
    certs.make_role(d, d, 'leader', name='viewer')
    return d


def test_private_keys_are_0600_and_certificates_readable(ca_dir):
    for name in ('ca', 'router', 'leader', 'follower', 'viewer'):
        assert stat.S_IMODE((ca_dir / f'{name}.key').stat().st_mode) == 0o600
        assert (ca_dir / f'{name}.pem').read_bytes().startswith(b'-----BEGIN CERTIFICATE')


@pytest.mark.skipif(shutil.which('openssl') is None, reason='needs the openssl command')
def test_openssl_verifies_each_role_certificate_against_the_ca(ca_dir):
    for name in ('router', 'leader', 'follower'):
        out = subprocess.run(['openssl', 'verify', '-CAfile', str(ca_dir / 'ca.pem'),
                              str(ca_dir / f'{name}.pem')], capture_output=True, text=True)
        assert out.returncode == 0 and out.stdout.strip().endswith('OK'), out
        text = subprocess.run(['openssl', 'x509', '-in', str(ca_dir / f'{name}.pem'),
                               '-noout', '-subject', '-ext', 'subjectAltName'],
                              capture_output=True, text=True, check=True).stdout
        assert f'CN={name}' in text.replace(' = ', '=')
        assert 'IP Address:10.0.0.1' in text and 'DNS:robot.example.org' in text


def test_a_good_certificate_gives_its_identity_and_key(ca_dir):
    identity, key = certs.check_role_certificate(ca_dir / 'ca.pem', ca_dir / 'leader.pem',
                                                 ca_dir / 'leader.key', 'leader')
    assert identity.common_name == 'leader'
    assert 364 < identity.days_left() <= 365
    message = b'x'
    identity.public_key.verify(key.sign(message), message)  # the pair belongs together


def one_line(err) -> str:
    text = str(err.value)
    assert '\n' not in text
    return text


def test_each_bad_certificate_gets_one_line_naming_the_file(ca_dir, tmp_path):
    ca, pem, key = ca_dir / 'ca.pem', ca_dir / 'leader.pem', ca_dir / 'leader.key'
    with pytest.raises(certs.CertError) as err:
        certs.check_role_certificate(ca, tmp_path / 'nope.pem', key, 'leader')
    assert one_line(err) == f'{tmp_path / "nope.pem"}: certificate file missing'
    with pytest.raises(certs.CertError) as err:  # the role is the common name
        certs.check_role_certificate(ca, ca_dir / 'viewer.pem', ca_dir / 'viewer.key',
                                     'leader')
    assert str(ca_dir / 'viewer.pem') in one_line(err) and "issued to 'viewer'" in str(err.value)
    other = tmp_path / 'other'
    certs.make_ca(other)
    certs.make_role(other, other, 'leader')
    with pytest.raises(certs.CertError) as err:
        certs.check_role_certificate(ca, other / 'leader.pem', other / 'leader.key', 'leader')
    assert 'from another CA' in one_line(err) and str(other / 'leader.pem') in str(err.value)
    old = tmp_path / 'old'
    start = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(days=40)
    certs.make_role(ca_dir, old, 'leader', days=30, not_before=start)
    with pytest.raises(certs.CertError) as err:
        certs.check_role_certificate(ca, old / 'leader.pem', old / 'leader.key', 'leader')
    expiry = (start + datetime.timedelta(days=30)).strftime('%Y-%m-%d')
    assert f'expired on {expiry}' in one_line(err) and str(old / 'leader.pem') in str(err.value)
    with pytest.raises(certs.CertError) as err:  # a key of another certificate
        certs.check_role_certificate(ca, pem, ca_dir / 'follower.key', 'leader')
    assert 'does not belong to' in one_line(err)
    (tmp_path / 'garbage.pem').write_text('hello')
    with pytest.raises(certs.CertError) as err:
        certs.check_role_certificate(ca, tmp_path / 'garbage.pem', key, 'leader')
    assert 'not a PEM certificate' in one_line(err)


def test_a_second_ca_is_not_made_over_the_first(ca_dir):
    with pytest.raises(certs.CertError, match='already exists'):
        certs.make_ca(ca_dir)
