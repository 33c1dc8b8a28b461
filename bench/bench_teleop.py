"""Teleoperation round trip on loopback, no added delay: teleop_bridge and remote_sim as
separate processes; this process plays the exoskeleton (publishes /exo/joint_states at
500 Hz) and moves the hand 7 mm down, into the follower's floor 0.1 mm below it, and out
again every 0.1 s. The follower weighs 10 g, so its own motion adds about 1 ms.

Round trip = first /teleop/feedback_torque with contact torque - the joint state that moved
the hand into the floor: exo -> bridge -> (pose, 127.0.0.1 datagram) -> teleop_link ->
(DDS, the follower's domain) -> remote_sim -> (wrench) -> teleop_link -> bridge -> (torque)
-> exo: four DDS hops and two datagrams, plus one remote_sim tick and one bridge sample (the
bridge reads the link at each joint state). Also the
rates achieved: feedback torques and follower wrenches received per second. Asserts
nothing.

Run: `python bench/bench_teleop.py [--duration 30]` with env.sh sourced (or `make bench`).
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

RATE_HZ = 500.0
STEP_EVERY = 50  # samples (0.1 s) between in and out


def postures():
    """(q outside, q 5 mm inside the floor, floor z) from the model."""
    from exo_teleop.core.model import ExoModel
    state = ExoModel().state()
    q_out = np.array([0.0, 0.3, 0.0, 0.6])

    def hand_z(q):
        return state.update(q, np.zeros(4), coriolis=False).frame_pose('hand')[2, 3]
    z0 = hand_z(q_out)
    dq = np.array([0.0, 0.0, 0.0, 1e-4])
    dz = (hand_z(q_out + dq) - z0) / 1e-4
    floor_z = z0 - 1e-4
    q_in = q_out + dq / 1e-4 * (-0.007 / dz)  # hand 7 mm lower: 5 mm into the floor
    return q_out, q_in, floor_z


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--out', default='out/bench_teleop.json')
    args = parser.parse_args()
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    from exo_teleop.nodes.common import joint_state
    from exo_teleop.tools.bringup import REMOTE_SIM_DOMAIN_OFFSET, remote_sim_env
    q_out, q_in, floor_z = postures()
    # the follower on the next domain, reached through the bridge's teleop_link (as bringup
    # --teleop sim does): the path a remote robot's data takes
    remote_domain = (int(os.environ.get('ROS_DOMAIN_ID', '0')) + REMOTE_SIM_DOMAIN_OFFSET) % 233
    py = [sys.executable, '-m']
    procs = [
        subprocess.Popen(py + ['exo_teleop.nodes.remote_sim', '--ros-args', '-p',
                               f'wall_point_m:=[0.0, 0.0, {floor_z}]', '-p',
                               'wall_normal:=[0.0, 0.0, -1.0]', '-p', 'rate_hz:=1000.0',
                               # a 10 g follower (316 rad/s): its motion adds ~1 ms, not 30
                               '-p', 'mass_kg:=0.01', '-p', 'damping_n_s_m:=6.0'],
                         env=remote_sim_env(),
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        subprocess.Popen(py + ['exo_teleop.nodes.teleop_bridge', '--ros-args', '-p',
                               'passivity:=false', '-p', 'fade_up_s:=0.001', '-p',
                               f'remote_domain_id:={remote_domain}', '-p',
                               'remote_discovery_range:=LOCALHOST'],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    rclpy.init()
    node = rclpy.create_node('bench_teleop')
    state = {'k': 0, 'inside': False, 'sent_at': None, 'rtt': [], 'torques': 0, 'wrenches': 0}

    def on_torque(msg):
        state['torques'] += 1
        if state['sent_at'] is not None and max(map(abs, msg.effort)) > 1e-3:
            state['rtt'].append(time.monotonic() - state['sent_at'])
            state['sent_at'] = None

    def on_wrench(msg):
        state['wrenches'] += 1

    def tick():
        k = state['k'] = state['k'] + 1
        if k % STEP_EVERY == 0 and measuring:
            state['inside'] = not state['inside']
            state['sent_at'] = time.monotonic() if state['inside'] else None
        q = q_in if state['inside'] else q_out
        pub.publish(joint_state(node.get_clock().now().to_msg(), q, [0.0] * 4, [0.0] * 4))
    pub = node.create_publisher(JointState, '/exo/joint_states', 10)
    node.create_subscription(JointState, '/teleop/feedback_torque', on_torque, 10)
    node.create_subscription(WrenchStamped, '/teleop/follower/wrench', on_wrench, 10)
    node.create_timer(1.0 / RATE_HZ, tick)
    measuring = False
    try:
        end = time.monotonic() + 3.0
        while time.monotonic() < end:  # discovery, the follower settles at the first pose
            rclpy.spin_once(node, timeout_sec=0.01)
        measuring = True
        state['torques'] = state['wrenches'] = 0
        t0 = time.monotonic()
        while time.monotonic() - t0 < args.duration:
            rclpy.spin_once(node, timeout_sec=0.01)
        span = time.monotonic() - t0
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for proc in procs:
            proc.terminate()
            proc.wait(timeout=10)
    rtt_ms = np.array(state['rtt']) * 1e3
    row = {'contacts': int(len(rtt_ms)), 'rtt_p50_ms': float(np.percentile(rtt_ms, 50)),
           'rtt_p99_ms': float(np.percentile(rtt_ms, 99)), 'rtt_max_ms': float(rtt_ms.max()),
           'feedback_hz': state['torques'] / span, 'wrench_hz': state['wrenches'] / span}
    print(f'\nteleop round trip on loopback, {args.duration:g} s, joint states at '
          f'{RATE_HZ:g} Hz, remote_sim at 1 kHz\n')
    print('| contacts | round trip p50 / p99 / max ms | feedback torque Hz | follower wrench Hz |')
    print('|---|---|---|---|')
    print(f"| {row['contacts']} | {row['rtt_p50_ms']:.2f} / {row['rtt_p99_ms']:.2f} / "
          f"{row['rtt_max_ms']:.1f} | {row['feedback_hz']:.0f} | {row['wrench_hz']:.0f} |")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(row, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
