"""On the follower's host: every /teleop/leader/pose its local graph carries, for SECONDS;
prints {"poses", "forged", "first_unix_s"} (forged: position x = the intruder's value)
then, or at SIGINT / SIGTERM. Usage: pose_probe.py SECONDS FORGED_X"""

import json
import signal
import sys
import time


def main() -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import qos_profile_sensor_data
    seconds, forged_x = float(sys.argv[1]), float(sys.argv[2])
    stopped = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *a: stopped.append(1))
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node('pose_probe')
    counts = {'poses': 0, 'forged': 0, 'first_unix_s': None}

    def on_pose(msg):
        counts['poses'] += 1
        counts['first_unix_s'] = counts['first_unix_s'] or time.time()
        counts['forged'] += msg.pose.position.x == forged_x
    node.create_subscription(PoseStamped, '/teleop/leader/pose', on_pose,
                             qos_profile_sensor_data)
    sys.stdout.write('probe: ready\n')
    sys.stdout.flush()
    end = time.monotonic() + seconds
    while time.monotonic() < end and not stopped:
        rclpy.spin_once(node, timeout_sec=0.05)
    sys.stdout.write(json.dumps(counts) + '\n')
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
