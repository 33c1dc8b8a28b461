"""`remote_sim`: a simulated follower robot for demos and tests (core/remote.py).

Subscribes /teleop/leader/pose (PoseStamped, the leader hand in exo_base after the bridge's
workspace scaling); a point robot tracks it with impedance control and touches a virtual
wall; publishes /teleop/follower/wrench (WrenchStamped in `frame_id`, the wall's force on
the tool). The follower starts at the first pose it receives; its target velocity is the
difference of the last two poses over the difference of their stamps (the leader's clock: a
burst of poses after a network stall is not a fast motion; over their arrival times when the
stamps do not advance), zero once no pose came for 50 ms. `delay_s` delays both
directions (round trip = 2 delay_s), `loss` drops that fraction of the messages in each
direction, and `stall_prob` holds that fraction `stall_ms` longer, with what follows it (order
is kept, as TCP keeps it: link/relay.py does the same to a TCP stream), all in the
application (this kernel has no netem). Poses that are not finite are
rejected and counted.

`remote` says how it meets the leader: `dds` (default), its own participant where the ROS
variables say (a robot's own graph: `teleop_link --transport zenoh --side follower` beside
it carries that graph's topics across Zenoh); `zenoh`, the follower's end of the Zenoh link
(link/zenoh_link.py, the same end teleop_link runs) in this process, configured by
`zenoh_config`: poses come from the link and wrenches go to it, signed and checked as
there. Its topics are published on its own graph too; its link's status is logged every
LINK_STATUS_LOG_S.

A host that stalls this process stops the follower's wrenches like a lost link would: each
gap of more than STALL_WARN_S between two of its cycles (real time) is logged with its
length, so that a link loss the leader reports can be told apart from one the host made
(bench/bench_faults.py reads these lines).
"""

import collections
import json
import math
import random
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message

from ..bag import cdr
from ..core.remote import FollowerParams, PointFollower
from ..mock.timing import GapMeter
from .common import ParameterError, accept, declare, float_list, run_node
from .intra import TopicNode

REF_VELOCITY_HOLD_S = 0.05  # the target velocity (pose differences) is trusted this long
STALL_WARN_S = 0.05  # a gap between two cycles longer than this is logged (real time)
STALL_LOG = 'stalled'  # the word of that log line: 'stalled 183 ms: ...'
LINK_STATUS_LOG_S = 10.0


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
        self.stall_prob = declare(self, 'stall_prob', 0.0, 'fraction of messages held stall_ms '
                                  'longer, with those after them, per direction',
                                  min_value=0.0, max_value=1.0)
        self.stall_ms = declare(self, 'stall_ms', 40.0, 'how long a stall holds [ms]',
                                min_value=0.0, max_value=5000.0)
        self._rng = random.Random(declare(self, 'seed', 0, 'seed of the loss and the stalls',
                                          read_only=True))
        self._last_due = {'in': 0.0, 'out': 0.0}  # the latest due time queued, per direction
        self.incoming = collections.deque()  # (due time, stamp [s], position)
        self.outgoing = collections.deque()  # (due time, message)
        self.x_ref = None
        self._last_ref = None
        self.v_ref = np.zeros(3)
        self.counts = {'poses': 0, 'rejected_poses': 0, 'dropped': 0, 'held': 0, 'stalls': 0}
        self.cycle_gaps = GapMeter()  # real time between two cycles [s]
        self.wrench_pub = self.create_publisher(WrenchStamped, '/teleop/follower/wrench', 10)
        self.create_subscription(PoseStamped, '/teleop/leader/pose', self._on_pose,
                                 qos_profile_sensor_data)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.create_timer(1.0 / self.rate_hz, self._tick)
        self.link = self._start_link()

    def _start_link(self):
        """The follower's end of the Zenoh link (remote = zenoh), else None."""
        remote = declare(self, 'remote', 'dds', 'dds | zenoh (the link in this process)',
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
        from ..link.zenoh_link import ZenohLink
        from .teleop_link_zenoh import link_settings
        log = self.get_logger()
        settings, error = link_settings(config, name, 'follower', signed, log.warn)
        if error is not None:
            raise ParameterError(f'zenoh_config: {error}')
        link = ZenohLink(settings, 'follower', peer, signed, log=log.info,  # polled, each cycle
                         receive=('/teleop/leader/pose',))  # as on DDS: the joints unused
        link.start()
        self.create_timer(LINK_STATUS_LOG_S, lambda: log.info(
            f'zenoh link status {json.dumps(link.status())}'))
        log.info(f'zenoh link: {config}')
        return link

    def _on_parameters(self, params):
        for p in params:
            if p.name in ('delay_s', 'loss', 'stall_prob', 'stall_ms'):
                setattr(self, p.name, p.value)
        return accept()

    def _due(self, direction: str, now: float) -> float:
        """When a message queued now goes out: after delay_s (and a stall, sometimes), never
        before the one queued ahead of it."""
        due = now + self.delay_s
        if self.stall_prob > 0.0 and self._rng.random() < self.stall_prob:
            due += self.stall_ms / 1e3
            self.counts['held'] += 1
        self._last_due[direction] = max(due, self._last_due[direction])
        return self._last_due[direction]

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
        stamp_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.incoming.append((self._due('in', self.now_s()), stamp_s, position))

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
        for _, data in self.link.poll() if self.link is not None else ():  # poses only
            self._on_pose(deserialize_message(data, PoseStamped))
        now = self.now_s()
        dt = 1.0 / self.rate_hz
        while self.incoming and self.incoming[0][0] <= now:
            _, stamp_s, position = self.incoming.popleft()
            position = np.array(position)
            if self.x_ref is None:
                self.robot.reset(position)
            elif self._last_ref is not None:
                last_s, last_stamp_s, last_position = self._last_ref
                span_s = stamp_s - last_stamp_s
                if span_s <= 0.0:
                    span_s = max(now - last_s, dt)
                self.v_ref = (position - last_position) / span_s
            self.x_ref, self._last_ref = position, (now, stamp_s, position)
        if self.x_ref is None:
            return
        if now - self._last_ref[0] > REF_VELOCITY_HOLD_S:
            self.v_ref[:] = 0.0  # no new pose: the target stands still
        force = self.robot.step(self.x_ref, self.v_ref, dt)
        msg = WrenchStamped()
        msg.header.stamp = self.stamp_now()
        msg.header.frame_id = self.frame_id
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = force.tolist()
        if not self._drop():
            self.outgoing.append((self._due('out', now), msg))
        while self.outgoing and self.outgoing[0][0] <= now:
            self._publish_wrench(self.outgoing.popleft()[1])

    def _publish_wrench(self, msg: WrenchStamped) -> None:
        """To the link, then on this graph (serialized once for both, by bag/cdr.py): the
        link is the haptic path, the graph's copy is for whoever records or plots here."""
        if self.link is None:
            self.wrench_pub.publish(msg)  # a composed subscriber takes the message itself
            return
        data = cdr.wrench_stamped(msg)
        self.link.send('/teleop/follower/wrench', data)
        self.wrench_pub.publish(data)

    def close(self) -> None:
        """Close the link, if any."""
        if self.link is not None:
            self.link.close()
            self.link.log(f'zenoh link status {json.dumps(self.link.status())}')


def main(args=None):
    return run_node(RemoteSim, args)


if __name__ == '__main__':
    raise SystemExit(main())
