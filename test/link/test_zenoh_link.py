"""The link on Zenoh, in one process on 127.0.0.1: a router with the shipped access-control
list, the leader's and the follower's ends, and intruders (test/link/intruder.py). What is
asserted is what arrives at each end: the exact bytes sent, and nothing of the intruders'."""

import time

import pytest
from intruder import FORGED_FORCE_N, forged_wrench, inject, try_connect
from zenoh_site import End, make_site, open_router

from exo_teleop.link import signing

POSE = b'\x00\x01\x00\x00' + bytes(range(60))  # CDR bytes: carried, never decoded
WRENCH = b'\x00\x01\x00\x00' + bytes(range(100, 160))


def settle(ends, seconds=0.3):
    time.sleep(seconds)
    return ends


@pytest.fixture
def site(tmp_path):
    d = make_site(tmp_path)
    router = open_router(d)
    leader, follower = End(d, 'leader'), End(d, 'follower')
    assert leader.wait_up() and follower.wait_up(), (leader.link.status(),
                                                     follower.link.status())
    yield d, leader, follower
    leader.close()
    follower.close()
    router.close()


def test_the_cdr_bytes_cross_both_ways_signed_and_the_round_trip_is_measured(site):
    d, leader, follower = site
    for _ in range(20):
        leader.link.send('/teleop/leader/pose', POSE)
        follower.link.send('/teleop/follower/wrench', WRENCH)
        time.sleep(0.01)
    time.sleep(0.5)
    assert follower.got.count(('/teleop/leader/pose', POSE)) == 20
    assert leader.got.count(('/teleop/follower/wrench', WRENCH)) == 20
    status = leader.link.status()
    assert status['peer'] == 'follower' and follower.link.status()['peer'] == 'leader'
    assert 0.0 < status['rtt_ms_p50'] < 1000.0
    assert sum(v for k, v in status.items() if k.startswith('refused_')) == 0, status


def test_intruders_without_a_certificate_or_from_another_ca_do_not_connect(site):
    d, leader, _ = site
    assert not try_connect(str(d / 'nocert.json5'))['connected']
    assert not try_connect(str(d / 'rogue.json5'))['connected']  # CN=follower, other CA
    assert try_connect(str(d / 'viewer.json5'))['connected']  # this CA: it gets in...


def test_a_certified_viewer_moves_nothing_through_the_acl(site):
    d, leader, follower = site
    sent = inject(str(d / 'viewer.json5'), 1.0)  # ...but its puts go nowhere
    assert sent['wrenches'] > 20 and sent['heard_genuine'] == 0
    assert not [data for _, data in leader.got if data == forged_wrench()]
    assert not follower.got
    assert leader.link.status()['refused_unsigned'] == 0  # stopped at the router


def test_the_acl_refuses_a_viewer_that_sends_at_the_router(tmp_path):
    """A client that knows of the subscriptions does send (a modified client would send
    anyway): the router's ingress rule is what drops its puts."""
    d = make_site(tmp_path, viewer_sees_subscribers=True)
    router = open_router(d)
    leader, follower = End(d, 'leader'), End(d, 'follower')
    try:
        assert leader.wait_up() and follower.wait_up()
        sent = inject(str(d / 'viewer.json5'), 1.0)
        assert sent['matched'] and sent['wrenches'] > 20, sent  # it did send
        time.sleep(0.3)
        assert not [data for _, data in leader.got if data == forged_wrench()]
        assert not follower.got
    finally:
        leader.close()
        follower.close()
        router.close()


def test_without_the_acl_the_leader_refuses_by_reason(tmp_path):
    d = make_site(tmp_path, acl=False)
    router = open_router(d)
    leader, follower = End(d, 'leader'), End(d, 'follower')
    try:
        assert leader.wait_up() and follower.wait_up()
        from exo_teleop.link import certs
        identity, key = certs.check_role_certificate(
            d / 'certs' / 'ca.pem', d / 'certs' / 'viewer.pem', d / 'certs' / 'viewer.key',
            'viewer')
        viewer = signing.Channel(key, identity.fingerprint,
                                 certs.load_certificate(d / 'certs' / 'ca.pem'), 'leader')

        def genuine():
            while not stop:
                follower.link.send('/teleop/follower/wrench', WRENCH)
                time.sleep(0.01)
        import threading
        stop = False
        thread = threading.Thread(target=genuine)
        thread.start()
        unsigned = inject(str(d / 'viewer.json5'), 1.0, replay=True)
        signed = inject(str(d / 'viewer.json5'), 0.5, signer=viewer)
        stop = True
        thread.join()
        time.sleep(0.3)
        status = leader.link.status()
        assert unsigned['matched'] and unsigned['replays'] > 10 and signed['wrenches'] > 10
        assert status['refused_unsigned'] >= unsigned['wrenches'] * 0.9
        assert status['refused_replayed'] >= unsigned['replays'] * 0.9
        assert status['refused_unknown_signer'] >= signed['wrenches'] * 0.9
        assert not [data for _, data in leader.got if data != WRENCH]
        assert leader.got.count(('/teleop/follower/wrench', WRENCH)) > 50
    finally:
        leader.close()
        follower.close()
        router.close()


def test_without_signatures_an_unsigned_follower_is_accepted_and_the_viewer_still_stopped(
        tmp_path):
    d = make_site(tmp_path)
    router = open_router(d)
    leader = End(d, 'leader', require_signature=False)
    try:
        time.sleep(1.0)
        from intruder import open_session
        bridge = open_session(str(d / 'follower.json5'))  # a standard bridge: no signature
        time.sleep(0.5)
        for _ in range(10):
            bridge.put('teleop/follower/wrench', WRENCH)
            time.sleep(0.01)
        inject(str(d / 'viewer.json5'), 0.5)
        time.sleep(0.3)
        bridge.close()
        assert leader.got.count(('/teleop/follower/wrench', WRENCH)) == 10
        assert not [data for _, data in leader.got if data != WRENCH]
        assert leader.link.status()['accepted_unsigned'] == 10
        assert str(FORGED_FORCE_N)  # the viewer's value, absent above
    finally:
        leader.close()
        router.close()


@pytest.mark.realtime
@pytest.mark.parametrize('polled', [False, True], ids=['wrenches to the leader',
                                                      'poses to a polled follower'])
def test_the_link_resumes_within_2_s_of_the_router_coming_back(tmp_path, polled):
    d = make_site(tmp_path)
    router = open_router(d)
    leader, follower = End(d, 'leader'), End(d, 'follower', polled=polled)
    sender, receiver, topic, data = ((leader, follower, '/teleop/leader/pose', POSE) if polled
                                     else (follower, leader, '/teleop/follower/wrench', WRENCH))
    try:
        assert leader.wait_up() and follower.wait_up()
        router.close()
        time.sleep(1.5)
        sender.link.send(topic, data)
        receiver.pump()
        assert receiver.link.status()['state'] == 'down'
        lost = len(receiver.got)
        router = open_router(d)
        back = time.monotonic()
        while len(receiver.got) == lost and time.monotonic() - back < 10.0:
            sender.link.send(topic, data)
            time.sleep(0.01)
            receiver.pump()
        resumed_s = time.monotonic() - back
        assert len(receiver.got) > lost and resumed_s < 2.0, resumed_s
    finally:
        leader.close()
        follower.close()
        router.close()


def test_with_signatures_off_an_unsigned_follower_wrench_becomes_feedback_torque(ros, tmp_path):
    """The standard-bridge path end to end: teleop_bridge (require_signature false) and its
    link process; a plain Zenoh client with the follower's certificate puts the CDR of a
    WrenchStamped without any attachment, as zenoh-bridge-ros2dds does: the bridge turns it
    into feedback torque, and says the ACL is the only guard. The viewer's wrench, alone,
    gives none."""
    from geometry_msgs.msg import WrenchStamped
    from intruder import open_session
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from exo_teleop.nodes.common import joint_state
    from exo_teleop.nodes.teleop_bridge import TeleopBridge
    d = make_site(tmp_path)
    router = open_router(d)
    bridge = TeleopBridge(parameter_overrides=[
        Parameter('remote', value='zenoh'), Parameter('link_priority', value=0),
        Parameter('zenoh_config', value=str(d / 'leader.json5')),
        Parameter('require_signature', value=False), Parameter('fade_up_s', value=0.01)])
    torques, diags = [], []
    bridge.pubs['torque'].publish = torques.append
    bridge.pubs['diag'].publish = diags.append
    executor = SingleThreadedExecutor()
    executor.add_node(bridge)
    msg = WrenchStamped()
    msg.header.frame_id = 'tool'
    msg.wrench.force.z = 8.0
    cdr = serialize_message(msg)
    assert cdr[:4] == b'\x00\x01\x00\x00'

    def run(session, seconds, payload):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            session.put('teleop/follower/wrench', payload)
            bridge._on_joint_state(joint_state(bridge.get_clock().now().to_msg(),
                                               [0.0, 0.3, 0.0, 0.6], [0.0] * 4, [0.0] * 4))
            executor.spin_once(timeout_sec=0.005)
    viewer = open_session(str(d / 'viewer.json5'))
    robot = open_session(str(d / 'follower.json5'))
    try:
        time.sleep(1.0)
        run(viewer, 2.0, forged_wrench())
        viewer_torque = max(max(map(abs, t.effort)) for t in torques)
        torques.clear()
        run(robot, 2.0, cdr)
        bridge._publish_diagnostics()
    finally:
        viewer.close()
        robot.close()
        executor.remove_node(bridge)
        bridge.close()
        bridge.destroy_node()
        router.close()
    assert viewer_torque == 0.0
    assert max(max(map(abs, t.effort)) for t in torques) > 0.1
    status = diags[-1].status[0]
    values = {v.key: v.value for v in status.values}
    assert int(values['link_accepted_unsigned']) > 50, values
    assert 'the router ACL is the only guard' in status.message and status.level == b'\x01'
