"""An intruder on the router's network, as a script (it runs in a network namespace of its
own in test_three_hosts) and as functions (test_zenoh_link).

    python intruder.py connect CONFIG            try to open a session; print {"connected"}
    python intruder.py inject CONFIG SECONDS [--replay] [--force N]
        put forged wrenches (force x = N, FORGED_FORCE_N by default, unsigned) and poses
        (and, with --replay, copies of the genuine follower wrenches it hears) for SECONDS;
        print what it sent and heard. With a follower's certificate and a small N it is a
        robot behind zenoh-bridge-ros2dds, which puts the plain CDR without a proof.
"""

import json
import sys
import time

FORGED_FORCE_N = 12345.0  # a value nothing genuine has: the tests look for it
FRESH_S = 0.5  # a replay put again within this of the sample's stamp: well inside max_age_s
WRENCH_KEY, POSE_KEY = 'teleop/follower/wrench', 'teleop/leader/pose'


def forged_wrench(force_n: float = FORGED_FORCE_N) -> bytes:
    """CDR of a WrenchStamped (frame 'tool', force x = force_n), built by hand: an
    encapsulation header, stamp, frame_id, force, torque."""
    import struct
    frame = b'tool\0'
    body = struct.pack('<iI', 1, 0) + struct.pack('<I', len(frame)) + frame
    body += b'\0' * (-len(body) % 8)  # the doubles are 8-aligned (from the body's start)
    body += struct.pack('<6d', force_n, 0.0, 0.0, 0.0, 0.0, 0.0)
    return b'\x00\x01\x00\x00' + body


def forged_pose() -> bytes:
    import struct
    frame = b'exo_base\0'
    body = struct.pack('<iI', 1, 0) + struct.pack('<I', len(frame)) + frame
    body += b'\0' * (-len(body) % 8)
    body += struct.pack('<7d', FORGED_FORCE_N, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    return b'\x00\x01\x00\x00' + body


def open_session(config_path: str):
    import zenoh

    from exo_teleop.link.zconfig import load_config
    config = load_config(config_path)
    config.insert_json5('connect/timeout_ms', '3000')
    return zenoh.open(config)


def try_connect(config_path: str) -> dict:
    try:
        session = open_session(config_path)
    except Exception as err:  # noqa: BLE001 - refused at the TLS handshake
        return {'connected': False, 'error': str(err).splitlines()[0][:200]}
    time.sleep(0.2)  # a peer's session returns before its link is up
    connected = bool(list(session.info.routers_zid()) or list(session.info.peers_zid()))
    session.close()
    return {'connected': connected}


def inject(config_path: str, seconds: float, sign: bool = False, replay: bool = False,
           signer=None, force_n: float = FORGED_FORCE_N) -> dict:
    """Forged wrenches and poses for `seconds` (and replays of what it hears)."""
    import zenoh
    session = open_session(config_path)
    heard, replayed = [], set()
    wrench, pose = forged_wrench(force_n), forged_pose()
    publishers = {key: session.declare_publisher(key) for key in (WRENCH_KEY, POSE_KEY)}
    # a publisher sends once it knows of a subscriber: wait for that (at most 3 s; never,
    # where the ACL hides the subscriptions from this client), before this session's own
    # subscriber exists, which would match at once
    waited = time.monotonic() + 3.0
    while time.monotonic() < waited and not publishers[WRENCH_KEY].matching_status.matching:
        time.sleep(0.05)
    # a channel, read in this thread (a callback in zenoh's thread that waits for the GIL
    # while this one puts can deadlock the two)
    sub = session.declare_subscriber(WRENCH_KEY, zenoh.handlers.FifoChannel(10000))
    from exo_teleop.link.signing import HEADER
    counts = {'wrenches': 0, 'poses': 0, 'replays': 0, 'replays_fresh': 0,
              'matched': publishers[WRENCH_KEY].matching_status.matching}
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        att = signer.attachment(WRENCH_KEY, wrench, time.time_ns()) if signer else None
        publishers[WRENCH_KEY].put(wrench, attachment=att)
        publishers[POSE_KEY].put(pose)
        counts['wrenches'] += 1
        counts['poses'] += 1
        while (sample := sub.try_recv()) is not None:
            heard.append((sample.payload.to_bytes(), sample.attachment.to_bytes()
                          if sample.attachment is not None else None))
        while replay and heard:
            payload, attachment = heard.pop(0)
            # each genuine sample once (this session hears its own puts too)
            if attachment is not None and payload != wrench and attachment not in replayed:
                replayed.add(attachment)
                counts['replays'] += 1
                # how old the copy is (its stamp, this host's clock): a starved intruder puts
                # some again after the link's max_age_s, and they are refused as stale
                stamp_ns = HEADER.unpack_from(attachment)[3] if len(attachment) >= HEADER.size \
                    else time.time_ns()
                counts['replays_fresh'] += time.time_ns() - stamp_ns <= FRESH_S * 1e9
                publishers[WRENCH_KEY].put(payload, attachment=attachment)
        time.sleep(0.01)
    counts['heard_genuine'] = len(replayed) + sum(1 for p, _ in heard if p != wrench)
    sub.undeclare()
    session.close()
    return counts


def main() -> int:
    mode, config = sys.argv[1], sys.argv[2]
    if mode == 'connect':
        out = try_connect(config)
    else:
        force = float(sys.argv[sys.argv.index('--force') + 1]) if '--force' in sys.argv \
            else FORGED_FORCE_N
        out = inject(config, float(sys.argv[3]), replay='--replay' in sys.argv, force_n=force)
    sys.stdout.write(json.dumps(out) + "\n")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
