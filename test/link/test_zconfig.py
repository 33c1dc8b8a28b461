"""The link's configuration (a standard Zenoh JSON5 file) and its key expressions.

The key mapping is zenoh-bridge-ros2dds's (ros2_utils.rs: ros2_name_to_key_expr and
key_expr_to_ros2_name; its README: a bridge with `namespace: "/botX"` prefixes every name
with it): checked on the names of that documentation."""

import json

import pytest

from exo_teleop.link import certs, deploy
from exo_teleop.link.certs import CertError
from exo_teleop.link.zconfig import LinkConfigError, key_to_ros_name, load_link, ros_name_to_key


@pytest.mark.parametrize('ros_name, namespace, key', [
    ('/rosout', '/', 'rosout'),
    ('/cmd_vel', '/', 'cmd_vel'),
    ('/tf_static', '/bot1', 'bot1/tf_static'),
    ('/teleop/leader/pose', '/', 'teleop/leader/pose'),
    ('/teleop/follower/wrench', '/botX', 'botX/teleop/follower/wrench'),
])
def test_keys_follow_zenoh_bridge_ros2dds(ros_name, namespace, key):
    assert ros_name_to_key(ros_name, namespace) == key
    assert key_to_ros_name(key, namespace) == ros_name


def test_a_key_from_another_namespace_keeps_its_prefix():
    assert key_to_ros_name('bot2/cmd_vel', '/bot1') == '/bot2/cmd_vel'
    with pytest.raises(ValueError):
        ros_name_to_key('relative/name')


@pytest.fixture(scope='module')
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp('site')
    return deploy.make_deployment(d, ['tls/127.0.0.1:7447'], ['127.0.0.1'])


def test_the_shipped_files_load_as_they_are(site):
    leader = load_link(site / 'leader.json5', 'leader', 'leader')
    assert leader.mode == 'client' and leader.endpoints == ['tls/127.0.0.1:7447']
    assert leader.identity.common_name == 'leader' and not leader.insecure
    # relative certificate paths are resolved against the file's directory
    tls = json.loads(leader.config.get_json('transport/link/tls'))
    assert tls['connect_certificate'] == str(site / 'certs' / 'leader.pem')
    router = load_link(site / 'router.json5', 'router', None)
    assert json.loads(router.config.get_json('access_control/enabled')) is True


def rewrite(site, name, old, new):
    path = site / f'bad_{name}.json5'
    text = (site / 'leader.json5').read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    return path


def test_bad_configurations_get_one_line_naming_the_file_and_key(site, tmp_path):
    cases = [
        (rewrite(site, 'tcp', '"tls/127.0.0.1:7447"', '"tcp/127.0.0.1:7447"'),
         "plaintext endpoint 'tcp/127.0.0.1:7447' refused"),
        (rewrite(site, 'mtls', 'enable_mtls: true', 'enable_mtls: false'),
         'enable_mtls must be true'),
        (rewrite(site, 'nokey', 'connect_private_key: "certs/leader.key",', ''),
         'transport/link/tls/connect_private_key is not set'),
        (rewrite(site, 'mode', 'mode: "client"', 'mode: "router"'), "mode 'router'"),
        (rewrite(site, 'syntax', 'mode: "client",', 'mode: "client" oops'),
         'not a valid Zenoh configuration'),
        (rewrite(site, 'unknown', 'mode: "client",', 'mode: "client", insecure: true,'),
         'not a valid Zenoh configuration'),
        (tmp_path / 'absent.json5', 'Zenoh configuration file missing'),
    ]
    for path, text in cases:
        with pytest.raises(LinkConfigError) as err:
            load_link(path, 'leader', 'leader')
        assert str(err.value).startswith(f'{path}: ') and text in str(err.value), err.value
        assert '\n' not in str(err.value)
    with pytest.raises(CertError, match="issued to 'leader', expected 'follower'"):
        load_link(site / 'leader.json5', 'follower', 'follower')


def test_a_direct_link_listens_with_the_followers_certificate_and_list(tmp_path):
    """config/zenoh/follower-direct.json5: the follower listens (its listen pair is its
    identity) and holds the access-control list; the leader is a peer that connects and
    listens nowhere (a peer's default would be plaintext tcp/[::]:0)."""
    d = deploy.make_direct_deployment(tmp_path, 'tls/127.0.0.1:7448', ['127.0.0.1'])
    follower = load_link(d / 'follower.json5', 'follower', 'follower')
    assert follower.mode == 'peer' and follower.endpoints == ['tls/127.0.0.1:7448']
    assert follower.identity.common_name == 'follower'
    assert json.loads(follower.config.get_json('access_control/enabled')) is True
    leader = load_link(d / 'leader.json5', 'leader', 'leader')
    assert leader.mode == 'peer' and leader.endpoints == ['tls/127.0.0.1:7448']
    text = (d / 'follower.json5').read_text()
    cases = [
        (text.replace('listen_private_key: "certs/follower.key",', ''),
         'transport/link/tls/listen_private_key is not set'),
        (text.replace('listen_certificate: "certs/follower.pem",', 'listen_certificate: '
                      '"certs/follower.pem", connect_certificate: "certs/leader.pem", '
                      'connect_private_key: "certs/leader.key",').replace(
            'listen: {', 'connect: { endpoints: ["tls/127.0.0.1:7449"] },\n  listen: {'),
         "issued to 'leader', expected 'follower'"),
        (text.replace('listen_certificate: "certs/follower.pem",', 'listen_certificate: '
                      '"certs/follower.pem", connect_certificate: "other/follower.pem", '
                      'connect_private_key: "other/follower.key",').replace(
            'listen: {', 'connect: { endpoints: ["tls/127.0.0.1:7449"] },\n  listen: {'),
         'listen_certificate and connect_certificate differ'),
    ]
    certs.make_role(d / 'certs', d / 'other', 'follower', 'follower', ['127.0.0.1'])
    for i, (bad, message) in enumerate(cases):
        path = d / f'bad{i}.json5'
        path.write_text(bad)
        with pytest.raises((LinkConfigError, CertError), match=message) as err:
            load_link(path, 'follower', 'follower')
        assert '\n' not in str(err.value)
    plain = d / 'leader_plain.json5'
    plain.write_text('\n'.join(line for line in (d / 'leader.json5').read_text().splitlines()
                                if not line.startswith('  listen:')))
    with pytest.raises(LinkConfigError, match="plaintext endpoint 'tcp/"):
        load_link(plain, 'leader', 'leader')


def test_plaintext_only_with_insecure_in_the_metadata(site):
    path = rewrite(site, 'insecure', '{\n  mode: "client",',
                   '{\n  metadata: { insecure: true },\n  mode: "client",')
    path.write_text(path.read_text().replace('"tls/127.0.0.1:7447"', '"tcp/127.0.0.1:7447"'))
    settings = load_link(path, 'leader', 'leader')
    assert settings.insecure and settings.endpoints == ['tcp/127.0.0.1:7447']


def test_a_one_host_session_gets_a_deployment_of_its_own(tmp_path):
    """bringup --teleop with teleop_bridge.remote = zenoh: CA, certificates, a router on a
    free port of 127.0.0.1, the bridge and remote_sim pointed at it."""
    import stat

    from exo_teleop.link.deploy import local_sim_link
    config = {'teleop_bridge': {'remote': 'zenoh'}}
    router = local_sim_link(config, tmp_path / 'zenoh')
    assert router[:4] == ['exo_teleop.tools.cli', 'link', 'router', '--config']
    routed = load_link(router[4], 'router', None)
    leader = load_link(config['teleop_bridge']['zenoh_config'], 'leader', 'leader')
    follower = load_link(config['remote_sim']['zenoh_config'], 'follower', 'follower')
    assert routed.endpoints == leader.endpoints == follower.endpoints
    assert routed.endpoints[0].startswith('tls/127.0.0.1:')
    assert config['remote_sim']['remote'] == 'zenoh'
    assert stat.S_IMODE((tmp_path / 'zenoh' / 'certs' / 'ca.key').stat().st_mode) == 0o600
    assert local_sim_link(config, tmp_path / 'again') is None  # a file given: left alone
    assert local_sim_link({'teleop_bridge': {'remote': 'link'}}, tmp_path / 'dds') is None
