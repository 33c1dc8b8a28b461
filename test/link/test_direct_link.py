"""The link on Zenoh without a router, in one process on 127.0.0.1: the follower's end
listens with mutual TLS and holds the access-control list, the leader's end connects to it
(config/zenoh/follower-direct.json5). Asserted: the exact bytes that arrive at each end, and
nothing of the intruders'."""

import time

import pytest
from intruder import forged_pose, forged_wrench, inject, try_connect
from zenoh_site import End, free_port, make_direct_site

POSE = b'\x00\x01\x00\x00' + bytes(range(60))  # CDR bytes: carried, never decoded
WRENCH = b'\x00\x01\x00\x00' + bytes(range(100, 160))


def open_ends(d, polled_follower: bool = False, receive=None):
    follower = End(d, 'follower', polled=polled_follower, receive=receive)
    leader = End(d, 'leader')
    assert follower.wait_up() and leader.wait_up(), (leader.link.status(),
                                                     follower.link.status())
    return leader, follower


def test_the_cdr_bytes_cross_both_ways_signed_with_no_router(tmp_path):
    leader, follower = open_ends(make_direct_site(tmp_path))
    try:
        for _ in range(20):
            leader.link.send('/teleop/leader/pose', POSE)
            follower.link.send('/teleop/follower/wrench', WRENCH)
            time.sleep(0.01)
        time.sleep(0.5)
        assert follower.got == [('/teleop/leader/pose', POSE)] * 20
        assert leader.got == [('/teleop/follower/wrench', WRENCH)] * 20
        status = leader.link.status()
        assert status['peer'] == 'follower' and follower.link.status()['peer'] == 'leader'
        assert 0.0 < status['rtt_ms_p50'] < 1000.0
    finally:
        leader.close()
        follower.close()


def test_intruders_without_a_certificate_or_from_another_ca_do_not_connect(tmp_path):
    d = make_direct_site(tmp_path)
    follower = End(d, 'follower')
    try:
        assert not try_connect(str(d / 'nocert.json5'))['connected']
        assert not try_connect(str(d / 'rogue.json5'))['connected']  # CN=leader, other CA
        assert try_connect(str(d / 'viewer.json5'))['connected']  # this CA: it gets in...
    finally:
        follower.close()


def test_a_certified_viewer_moves_nothing_through_the_followers_list(tmp_path):
    leader, follower = open_ends(make_direct_site(tmp_path))
    try:
        sent = inject(str(tmp_path / 'viewer.json5'), 1.0)  # ...but its puts go nowhere
        time.sleep(0.3)
        assert sent['wrenches'] > 20 and sent['heard_genuine'] == 0
        assert forged_pose() not in [data for _, data in follower.got]
        assert forged_wrench() not in [data for _, data in leader.got]
        assert follower.link.status()['refused_unsigned'] == 0  # stopped by the list
    finally:
        leader.close()
        follower.close()


def test_without_the_list_the_viewers_poses_reach_the_follower_and_are_refused(tmp_path):
    leader, follower = open_ends(make_direct_site(tmp_path, acl=False))
    try:
        sent = inject(str(tmp_path / 'viewer.json5'), 1.0)
        time.sleep(0.3)
        status = follower.link.status()
        assert sent['poses'] > 20 and status['refused_unsigned'] >= sent['poses'] * 0.9
        assert not follower.got
    finally:
        leader.close()
        follower.close()


def test_a_polled_end_delivers_in_order_and_keeps_the_newest_when_its_ring_is_full(tmp_path):
    """remote_sim's way: no callback, the samples wait until its cycle polls; only the poses
    are taken (the joint states do not cross, nor are they checked)."""
    from exo_teleop.link.zenoh_link import RECEIVE_RING
    leader, follower = open_ends(make_direct_site(tmp_path), polled_follower=True,
                                 receive=('/teleop/leader/pose',))
    poses = [POSE[:-2] + i.to_bytes(2, 'little') for i in range(RECEIVE_RING + 100)]
    try:
        for pose in poses[:20]:
            leader.link.send('/teleop/leader/joint_states', pose)
            leader.link.send('/teleop/leader/pose', pose)
            time.sleep(0.005)
            follower.pump()  # a cycle every 5 ms
        time.sleep(0.3)
        follower.pump()
        assert follower.got == [('/teleop/leader/pose', p) for p in poses[:20]]
        assert follower.link.counts['ring_full'] == 0
        assert follower.link.counts['received'] == 20  # the poses; no joint state was checked
        assert not any(v for k, v in follower.link.status().items() if k.startswith('refused'))
        follower.got.clear()
        for pose in poses[20:]:  # the follower's loop stalls meanwhile: nothing polls
            leader.link.send('/teleop/leader/pose', pose)
            time.sleep(0.0005)
        time.sleep(0.3)
        follower.pump()
        got = [data for _, data in follower.got]
        assert len(got) == RECEIVE_RING  # the poses' ring kept its newest
        assert got == poses[len(poses) - len(got):]  # the newest, in order, none twice
        assert follower.link.counts['ring_full'] == 1
        assert follower.link.status()['state'] == 'up'
    finally:
        leader.close()
        follower.close()


def test_an_end_refuses_to_receive_a_topic_its_peer_does_not_send(tmp_path):
    from exo_teleop.link.zconfig import load_link
    from exo_teleop.link.zenoh_link import ZenohLink
    settings = load_link(make_direct_site(tmp_path) / 'follower.json5', 'follower', 'follower')
    with pytest.raises(ValueError, match=r"receive: not a topic of the leader: "
                                         r"\['/teleop/follower/wrench'\]"):
        ZenohLink(settings, 'follower', 'leader', True, receive=('/teleop/follower/wrench',))


@pytest.mark.parametrize('acl', [True, False])
def test_a_plaintext_link_carries_nothing_through_the_list(tmp_path, acl):
    """The list's subjects are certificate common names; a plaintext peer has none."""
    from exo_teleop.link import deploy
    deploy.make_direct_deployment(tmp_path, f'tcp/127.0.0.1:{free_port()}', ['127.0.0.1'],
                                  acl=acl)
    for side in ('leader', 'follower'):
        path = tmp_path / f'{side}.json5'
        path.write_text(path.read_text().replace('{', '{\n  metadata: { insecure: true },', 1))
    follower, leader = End(tmp_path, 'follower'), End(tmp_path, 'leader')
    try:
        up = follower.wait_up(timeout_s=3.0 if acl else 15.0)
        for _ in range(20):
            leader.link.send('/teleop/leader/pose', POSE)
            time.sleep(0.01)
        time.sleep(0.5)
        assert leader.link.connected()  # the connection is made, plaintext...
        if acl:  # ...and the list lets nothing of it through
            assert not up and follower.got == [] and follower.link.status()['peer'] == ''
        else:
            assert up and follower.got == [('/teleop/leader/pose', POSE)] * 20
    finally:
        leader.close()
        follower.close()
