"""`remote_sim`: a simulated follower robot for demos and tests (core/remote.py).

Subscribes /teleop/leader/pose (PoseStamped, the leader hand in exo_base after the bridge's
workspace scaling); a point robot tracks it with impedance control and touches a virtual
wall; publishes /teleop/follower/wrench (WrenchStamped in `frame_id`, the wall's force on
the tool). The follower starts at the first pose it receives; its target velocity is the
difference of the last two poses (zero once no pose came for 50 ms). `delay_s` delays both
directions (round trip = 2 delay_s) and `loss` drops that fraction of the messages in each
direction, in the application (this kernel has no netem). Poses that are not finite are
rejected and counted.

`remote` says how it meets the leader: `dds` (default), its own participant where the ROS
variables say; `zenoh`, the way a robot uses the project's link: remote_sim stays on this
host's graph and starts `teleop_link --transport zenoh --side follower` (nodes/
teleop_link_zenoh.py) with `zenoh_config`, which carries the topics across Zenoh.

A host that stalls this process stops the follower's wrenches like a lost link would: each
gap of more than STALL_WARN_S between two of its cycles (real time) is logged with its
length, so that a link loss the leader reports can be told apart from one the host made
(bench/bench_faults.py reads these lines).
"""

import collections
import math
import os
import random
import subprocess
import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.qos import qos_profile_sensor_data

from ..core.remote import FollowerParams, PointFollower
from ..mock.timing import GapMeter
from .common import ParameterError, accept, declare, die_with_parent, float_list, run_node
from .intra import TopicNode

REF_VELOCITY_HOLD_S = 0.05  # the target velocity (pose differences) is trusted this long
STALL_WARN_S = 0.05  # a gap between two cycles longer than this is logged (real time)
STALL_LOG = 'stalled'  # the word of that log line: 'stalled 183 ms: ...'


class RemoteSim(TopicNode):
    """The simulated follower (see module docstring)."""

    NAME = 'remote_sim'
    DDS_SCOPE = 'remote'  # it stands for the remote robot: the ROS variables say where it is

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        try:
            params = FollowerParams(
                mass_kg=declare(self, 'mass_kg', 2.0, 'point mass [kg]', read_only=True,
                                min_value=1e-3),
                stiffness_n_m=declare(self, 'stiffness_n_m', 1000.0, 'impedance K [N/m]',
                                      read_only=True, min_value=0.0),
                damping_n_s_m=declare(self, 'damping_n_s_m', 40.0, 'impedance D [N s/m]',
                                      read_only=True, min_value=0.0),
                wall_point_m=tuple(float_list(self, 'wall_point_m', [0.0, 0.0, 10.0],
                                              'a point of the wall surface [m]', length=3,
                                              read_only=True)),
                wall_normal=tuple(float_list(self, 'wall_normal', [0.0, 0.0, 1.0],
                                             'wall normal, pointing into the wall', length=3,
                                             read_only=True)),
                wall_stiffness_n_m=declare(self, 'wall_stiffness_n_m', 2000.0,
                                           'wall stiffness [N/m]', read_only=True,
                                           min_value=0.0),
                wall_damping_n_s_m=declare(self, 'wall_damping_n_s_m', 0.0,
                                           'wall damping [N s/m]', read_only=True,
                                           min_value=0.0))
        except ValueError as err:
            raise ParameterError(str(err)) from err
        self.rate_hz = declare(self, 'rate_hz', 500.0, 'simulation and publish rate [Hz]',
                               read_only=True, min_value=1.0, max_value=5000.0)
        self.delay_s = declare(self, 'delay_s', 0.0, 'one-way delay, each direction [s]',
                               min_value=0.0, max_value=5.0)
        self.loss = declare(self, 'loss', 0.0, 'fraction of messages dropped per direction',
                            min_value=0.0, max_value=1.0)
        self.frame_id = declare(self, 'frame_id', 'tool', 'frame of the published wrench',
                                read_only=True)
        self.robot = PointFollower(params)
        self._rng = random.Random(declare(self, 'seed', 0, 'seed of the loss', read_only=True))
        self.incoming = collections.deque()  # (due time, position)
        self.outgoing = collections.deque()  # (due time, message)
        self.x_ref = None
        self._last_ref = None
        self.v_ref = np.zeros(3)
        self.counts = {'poses': 0, 'rejected_poses': 0, 'dropped': 0, 'stalls': 0}
        self.cycle_gaps = GapMeter()  # real time between two cycles [s]
        self.wrench_pub = self.create_publisher(WrenchStamped, '/teleop/follower/wrench', 10)
        self.create_subscription(PoseStamped, '/teleop/leader/pose', self._on_pose,
                                 qos_profile_sensor_data)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.create_timer(1.0 / self.rate_hz, self._tick)
        self.link = self._start_link()

    def _start_link(self):
        """The follower's zenoh link process (remote = zenoh), else None."""
        remote = declare(self, 'remote', 'dds', 'dds | zenoh (through teleop_link)',
                         read_only=True)
        if remote not in ('dds', 'zenoh'):
            raise ParameterError(f"remote: must be one of ('dds', 'zenoh'), got {remote!r}")
        config = declare(self, 'zenoh_config', '', 'Zenoh JSON5 file (remote: zenoh)',
                         read_only=True)
        signed = declare(self, 'require_signature', True, 'refuse unsigned leader samples',
                         read_only=True)
        name = declare(self, 'zenoh_name', 'follower', 'common name of this end\'s '
                       'certificate', read_only=True)
        peer = declare(self, 'zenoh_peer_name', 'leader', 'common name the leader\'s '
                       'certificate must have', read_only=True)
        if remote == 'dds':
            return None
        if not config:
            raise ParameterError('zenoh_config: remote zenoh needs a Zenoh configuration file')
        child = subprocess.Popen(  # noqa: PLW1509 - prctl only, no locks taken
            [sys.executable, '-m', 'exo_teleop.nodes.teleop_link', '--transport', 'zenoh',
             '--side', 'follower', '--zenoh-config', os.path.abspath(config), '--name', name,
             '--peer-name', peer, '--require-signature', str(signed).lower()],
            preexec_fn=die_with_parent(os.getpid()))
        self.get_logger().info(f'zenoh link (pid {child.pid}): {config}')
        return child

    def _on_parameters(self, params):
        for p in params:
            if p.name in ('delay_s', 'loss'):
                setattr(self, p.name, p.value)
        return accept()

    def _drop(self) -> bool:
        if self.loss > 0.0 and self._rng.random() < self.loss:
            self.counts['dropped'] += 1
            return True
        return False

    def _on_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        position = [p.x, p.y, p.z]
        if not all(math.isfinite(v) for v in position):
            self.counts['rejected_poses'] += 1
            return
        if self._drop():
            return
        self.counts['poses'] += 1
        self.incoming.append((self.now_s() + self.delay_s, position))

    def _note_cycle(self) -> None:
        """Measure the real time since the previous cycle; log a stall."""
        gap_s = self.cycle_gaps.note(time.monotonic())
        if gap_s > STALL_WARN_S:
            self.counts['stalls'] += 1
            self.get_logger().warn(f'{STALL_LOG} {gap_s * 1e3:.0f} ms: no follower wrench '
                                   f'published meanwhile (longest so far '
                                   f'{self.cycle_gaps.max_s * 1e3:.0f} ms)')

    def _tick(self) -> None:
        self._note_cycle()
        now = self.now_s()
        dt = 1.0 / self.rate_hz
        while self.incoming and self.incoming[0][0] <= now:
            position = np.array(self.incoming.popleft()[1])
            if self.x_ref is None:
                self.robot.reset(position)
            elif self._last_ref is not None:
                self.v_ref = (position - self._last_ref[1]) / max(now - self._last_ref[0], dt)
            self.x_ref, self._last_ref = position, (now, position)
        if self.x_ref is None:
            return
        if now - self._last_ref[0] > REF_VELOCITY_HOLD_S:
            self.v_ref[:] = 0.0  # no new pose: the target stands still
        force = self.robot.step(self.x_ref, self.v_ref, dt)
        msg = WrenchStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = force.tolist()
        if not self._drop():
            self.outgoing.append((now + self.delay_s, msg))
        while self.outgoing and self.outgoing[0][0] <= now:
            self.wrench_pub.publish(self.outgoing.popleft()[1])

    def close(self) -> None:
        """Stop the link process, if any."""
        if self.link is not None and self.link.poll() is None:
            self.link.terminate()
            try:
                self.link.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                self.link.kill()
                self.link.wait()


def main(args=None):
    return run_node(RemoteSim, args)


if __name__ == '__main__':
    raise SystemExit(main())
