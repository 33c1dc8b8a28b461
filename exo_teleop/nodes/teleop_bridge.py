"""`teleop_bridge`: the exoskeleton as the leader of a remote robot (topics only).

At `leader_rate_hz` (250 Hz by default, by the joint states' stamps; 0 = every sample), the
leader's outputs, to the remote robot:
- /teleop/leader/joint_states: the joints mapped to the remote's (names, sign, scale,
  offset: core/teleop.py JointMap);
- /teleop/leader/pose: PoseStamped of the `hand` frame in exo_base, position through the
  workspace scale and the clutch (`~/clutch` std_srvs/SetBool: false = out, the pose holds;
  true = in, re-indexed so the remote does not jump).
A remote robot servos to these with its own controller; 4 ms between setpoints is well below
any network's delay, and 1 kHz would cost the leader's loop, the link and the remote four
times the messages for nothing it can feel. On every /exo/joint_states sample (the haptic
loop, at the loop's rate):
- /teleop/feedback_torque: JointState effort tau = J_hand^T [f; m] of the follower's contact
  wrench, mapped from its tool frame into exo_base (follower_rotation_rpy), scaled by
  force_scale / moment_scale and limited to feedback_torque_limit_nm. The controller adds it.
Passivity (one-port, core/passivity.py): the force-feedback port at the hand is observed,
PO = sum F . v dt + E_diss with F the feedback force against the hand motion; when PO < 0
damping alpha v is added. /teleop/passivity (Float64MultiArray) carries
[E_in, E_out, E_diss, PO, alpha] for inspection.
Link loss: no valid /teleop/follower/wrench for link_timeout_s -> the feedback fades to zero
within fade_down_s (50 ms) and a WARN (at zero the passivity account is reset: nothing is
damped for a debt of the lost connection); it fades back in over fade_up_s. A wrench with a
non-finite value or another frame_id than follower_frame_id is rejected and counted. Each
loss is counted on /diagnostics ('teleop_bridge: link': `link_losses`, and `link_lost_at_s`,
the node's clock at the newest LOSSES_KEPT: the system time in real time, for fault
campaigns).

The remote side (`remote`, read-only; nodes/bridge_remote.py): `link` (default) starts
`teleop_link` on DDS, the one process of the exoskeleton on the network; `zenoh` starts it on
Zenoh (mutual TLS, role certificates, signed samples; across networks through a router);
`graph` keeps the follower on this host's graph (tests). With a link, /teleop/leader/* go to
it over 127.0.0.1 (and are published on this host's graph for the recorder); the follower's
wrench comes back from it and is republished here on /teleop/follower/wrench once validated.
"""

import collections
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from ..bag import cdr
from ..core.model import ExoModel
from ..core.passivity import LeaderPassivity, PassivityParams
from ..core.safety import ON_SCHEDULE_FRACTION, OnScheduleAge
from ..core.teleop import (
    JointMap,
    LinkFade,
    WorkspaceMap,
    feedback_torque,
    quaternion_xyzw,
    rpy_matrix,
)
from . import link_datagrams
from .bridge_remote import RemoteLink, declare_remote
from .broadcast import diagnostics_qos
from .common import (
    ParameterError,
    accept,
    declare,
    diag_status,
    float_list,
    joint_state,
    publish_diagnostics,
    read_joint_state,
    run_node,
    stamp_s,
)
from .intra import TopicNode

MAX_DT_S = 0.05
PASSIVITY_EVERY = 10  # samples between /teleop/passivity messages
LEADER_RATE_HZ = 250.0  # default rate of the leader's outputs to the remote robot
LEADER_TOLERANCE = 0.1  # a sample up to this fraction of a leader period early is due (jitter)
LOSSES_KEPT = 16  # the newest link losses on /diagnostics (link_lost_at_s)


class TeleopBridge(TopicNode):
    """The bridge (see module docstring)."""

    NAME = 'teleop_bridge'

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        try:
            self.joint_map = JointMap(
                names=tuple(declare(self, 'remote_joints',
                                    ['shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow'],
                                    'remote joint names, in exo chain order', read_only=True)),
                sign=tuple(float_list(self, 'joint_sign', [1.0] * 4, '+1 / -1 per joint',
                                      read_only=True)),
                scale=tuple(float_list(self, 'joint_scale', [1.0] * 4, 'per joint',
                                       read_only=True)),
                offset_rad=tuple(float_list(self, 'joint_offset_rad', [0.0] * 4,
                                            'per joint [rad]', read_only=True)))
            self.workspace = WorkspaceMap(declare(
                self, 'workspace_scale', 1.0, 'remote motion per hand motion', read_only=True,
                min_value=1e-3, max_value=100.0))
        except ValueError as err:
            raise ParameterError(str(err)) from err
        self.follower_frame = declare(self, 'follower_frame_id', 'tool',
                                      'frame_id the follower wrench must have', read_only=True)
        self.R_map = rpy_matrix(float_list(self, 'follower_rotation_rpy', [0.0, 0.0, 0.0],
                                           'exo_base <- follower tool frame (roll pitch yaw)',
                                           length=3, read_only=True))
        self.force_scale = declare(self, 'force_scale', 0.5, 'felt force per contact force',
                                   min_value=0.0, max_value=10.0)
        self.moment_scale = declare(self, 'moment_scale', 0.0,
                                    'felt moment per contact moment', min_value=0.0,
                                    max_value=10.0)
        self.limit_nm = declare(self, 'feedback_torque_limit_nm', 5.0, 'per joint [N m]',
                                min_value=0.0, max_value=20.0)
        self.link_timeout_s = declare(self, 'link_timeout_s', 0.1,
                                      'older follower data -> link lost [s]', min_value=1e-3)
        self.fade = LinkFade(declare(self, 'fade_down_s', 0.05, 'fade out on link loss [s]',
                                     read_only=True, min_value=1e-3),
                             declare(self, 'fade_up_s', 0.5, 'fade back in [s]',
                                     read_only=True, min_value=1e-3))
        self.passivity_on = declare(self, 'passivity', True, 'one-port PO/PC on the feedback')
        self.pc = LeaderPassivity(PassivityParams(max_damping=declare(
            self, 'max_damping', 200.0, 'PC damping cap [N s/m]', read_only=True,
            min_value=1e-3)))
        self.state = ExoModel().state()
        self.wrench = np.zeros(6)
        # the follower wrench's age in this node's on-schedule time (core.safety.OnScheduleAge):
        # a stall of this host alone does not cut the link
        self.wrench_age = OnScheduleAge(ON_SCHEDULE_FRACTION * self.link_timeout_s)
        self.link_up = False
        self.counts = {'samples': 0, 'wrenches': 0, 'rejected_joint_states': 0,
                       'rejected_wrenches': 0, 'link_losses': 0}
        self.lost_at_s = collections.deque(maxlen=LOSSES_KEPT)  # node clock of each loss
        self._last_stamp = None
        self.leader_rate_hz = declare(self, 'leader_rate_hz', LEADER_RATE_HZ,
                                      'rate of /teleop/leader/* to the remote robot, by the '
                                      'joint states\' stamps (0 = every joint state) [Hz]',
                                      min_value=0.0, max_value=10000.0)
        self._next_leader_s = -math.inf
        self._engage_pending = declare(self, 'clutch_on_start', True,
                                       'engage the clutch at the first sample', read_only=True)
        self.pubs = {
            'joints': self.create_publisher(JointState, '/teleop/leader/joint_states', 10),
            'pose': self.create_publisher(PoseStamped, '/teleop/leader/pose', 10),
            'torque': self.create_publisher(JointState, '/teleop/feedback_torque', 10),
            'passivity': self.create_publisher(Float64MultiArray, '/teleop/passivity', 10),
            'diag': self.create_publisher(DiagnosticArray, '/diagnostics', diagnostics_qos())}
        self.link = self._start_link()
        if self.link is None:
            # best effort: matches a remote publishing reliable or best effort (a reliable
            # subscription would not hear a best-effort publisher); only the newest matters
            self.create_subscription(WrenchStamped, '/teleop/follower/wrench',
                                     self._on_wrench, qos_profile_sensor_data)
        else:
            self.pubs['wrench'] = self.create_publisher(WrenchStamped,
                                                        '/teleop/follower/wrench', 10)
            self.create_timer(link_datagrams.HELLO_EVERY_S / 2, self._watch_link)
        self.create_subscription(JointState, '/exo/joint_states', self._on_joint_state, 10)
        self.create_service(SetBool, '~/clutch', self._on_clutch)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.create_timer(1.0, self._publish_diagnostics)

    # -- the remote side ---------------------------------------------------------------------
    def _start_link(self):
        """The link process for `remote` = link | zenoh (bridge_remote.py), else None."""
        remote, link = declare_remote(self)
        return None if remote == 'graph' else RemoteLink(self, remote, link)

    def _drain_link(self, now: float) -> None:
        """Take the follower's wrenches from the link (every joint state)."""
        for payload in self.link.drain(now):
            try:
                msg = deserialize_message(payload, WrenchStamped)
            except Exception:  # noqa: BLE001 - any undecodable payload is dropped
                self.link.counts['malformed'] += 1
                continue
            if self._on_wrench(msg):
                self.pubs['wrench'].publish(msg)

    def _watch_link(self) -> None:
        """Timer: drain the link (also without joint states); notice a link process that
        is gone."""
        now = self.now_s()
        self._drain_link(now)
        self.link.watch(now)

    # -- inputs ---------------------------------------------------------------------------
    def _on_wrench(self, msg: WrenchStamped) -> bool:
        f, m = msg.wrench.force, msg.wrench.torque
        values = [f.x, f.y, f.z, m.x, m.y, m.z]
        if msg.header.frame_id != self.follower_frame or not all(map(math.isfinite, values)):
            self.counts['rejected_wrenches'] += 1
            self.get_logger().warn(
                f'/teleop/follower/wrench rejected: frame_id {msg.header.frame_id!r} '
                f'(expected {self.follower_frame!r}), values {values}',
                throttle_duration_sec=1.0)
            return False
        self.wrench = np.concatenate([self.R_map @ values[:3], self.R_map @ values[3:]])
        self.wrench_age.heard(self.now_s())
        self.counts['wrenches'] += 1
        return True

    def _on_clutch(self, request, response):
        if request.data:
            self._engage_pending = True
            response.message = 'clutch in at the next sample'
        else:
            self.workspace.release()
            response.message = 'clutch out: the leader pose holds'
        response.success = True
        return response

    def _on_joint_state(self, msg: JointState) -> None:
        read = read_joint_state(self, msg, '/exo/joint_states', 'position', 'velocity')
        if read is None:
            self.counts['rejected_joint_states'] += 1
            return
        q, qd = read
        t = stamp_s(msg)
        dt = 0.0 if self._last_stamp is None else min(max(t - self._last_stamp, 0.0), MAX_DT_S)
        self._last_stamp = t
        st = self.state.update_kinematics(q)
        if self._engage_pending:
            self._engage_pending = False
            self.workspace.engage(st.frame_pose('hand')[:3, 3])
        if self._leader_due(t):
            self._publish_leader(msg.header.stamp, q, qd, st.frame_pose('hand'))
        now = self.now_s()
        if self.link is not None:
            self._drain_link(now)
        tau = self._feedback(st.frame_jacobian('hand'), qd, dt, now)
        self.pubs['torque'].publish(joint_state(msg.header.stamp, effort=tau))
        self.counts['samples'] += 1
        if self.counts['samples'] % PASSIVITY_EVERY == 0:
            e = self.pc.energy
            self.pubs['passivity'].publish(Float64MultiArray(
                data=[e.e_in, e.e_out, e.e_diss, self.pc.po, self.pc.alpha]))

    def _leader_due(self, t: float) -> bool:
        """Whether the sample stamped t [s] is one of the leader's (leader_rate_hz)."""
        if not self.leader_rate_hz:
            return True
        period = 1.0 / self.leader_rate_hz
        ahead_s = self._next_leader_s - t  # > a period only after the clock jumped back
        if LEADER_TOLERANCE * period < ahead_s <= period:
            return False
        # the next one a period later; after a gap or a clock jump back, from this sample
        self._next_leader_s += period
        if not t - period < self._next_leader_s <= t + period:
            self._next_leader_s = t + period
        return True

    def _publish_leader(self, stamp, q, qd, hand_pose: np.ndarray) -> None:
        """/teleop/leader/joint_states and /teleop/leader/pose (and to the link)."""
        target = self.workspace.step(hand_pose[:3, 3])
        q_remote, qd_remote = self.joint_map.apply(q, qd)
        leader_joints = joint_state(stamp, q_remote, qd_remote, joints=self.joint_map.names)
        leader_pose = self._pose(stamp, target, hand_pose[:3, :3])
        for key, tag, msg in (('joints', link_datagrams.LEADER_JOINTS, leader_joints),
                              ('pose', link_datagrams.LEADER_POSE, leader_pose)):
            if self.link is None:
                self.pubs[key].publish(msg)
                continue
            data = cdr.serialize(msg, serialize_message)  # once, for the graph and the link
            self.pubs[key].publish(data)
            self.link.send(tag, data)

    # -- the feedback -------------------------------------------------------------------
    def _feedback(self, J_hand: np.ndarray, qd: np.ndarray, dt: float, now: float
                  ) -> np.ndarray:
        """tau [N m]: faded on link loss, passive, limited (module docstring)."""
        fresh = self.wrench_age.fresh(now, self.link_timeout_s) and \
            self.workspace.engaged
        if fresh != self.link_up:
            self.link_up = fresh
            if fresh:
                self.get_logger().info('follower wrench back: feedback fades in')
            else:
                self.counts['link_losses'] += 1
                self.lost_at_s.append(self.now_s())
                self.get_logger().warn('no follower wrench for '
                                       f'{self.link_timeout_s * 1e3:.0f} ms (or clutch out): '
                                       'feedback fades to zero')
        gain = self.fade.step(fresh, dt)
        if gain == 0.0:
            # faded out: the channel carries nothing, so it neither stores nor owes energy;
            # the passivity account closes with it (zero torque, not the controller damping
            # the hand for a debt of the connection that is gone)
            self.pc.reset()
            return np.zeros(len(qd))
        felt = gain * np.concatenate([self.force_scale * self.wrench[:3],
                                      self.moment_scale * self.wrench[3:]])
        if self.passivity_on and dt > 0.0:
            v_hand = J_hand[:3] @ qd
            # F_L = -felt force: the force the channel applies against the hand's motion
            felt[:3] = -self.pc.step(-felt[:3], v_hand, None, dt)
        return feedback_torque(J_hand, felt, self.limit_nm)

    def _pose(self, stamp, position, R) -> PoseStamped:
        msg = PoseStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = 'exo_base'
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position.tolist()
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_xyzw(R).tolist()
        return msg

    # -- parameters and diagnostics -------------------------------------------------------
    def _on_parameters(self, params):
        names = {'force_scale': 'force_scale', 'moment_scale': 'moment_scale',
                 'feedback_torque_limit_nm': 'limit_nm', 'link_timeout_s': 'link_timeout_s',
                 'passivity': 'passivity_on', 'leader_rate_hz': 'leader_rate_hz'}
        for p in params:
            if p.name in names:
                setattr(self, names[p.name], p.value)
            if p.name == 'link_timeout_s':
                self.wrench_age.max_step_s = ON_SCHEDULE_FRACTION * p.value
        return accept()

    def _publish_diagnostics(self) -> None:
        level = DiagnosticStatus.OK if self.link_up else DiagnosticStatus.WARN
        e = self.pc.energy
        values = dict(self.counts, feedback_gain=self.fade.gain, e_in_j=e.e_in,
                      e_out_j=e.e_out, e_diss_j=e.e_diss,
                      link_lost_at_s=' '.join(f'{t:.3f}' for t in self.lost_at_s))
        message = 'follower wrench fresh' if self.link_up else 'no follower wrench: feedback off'
        if self.link is not None:
            values.update(self.link.diagnostics())
            if not self.link.up():
                level = DiagnosticStatus.ERROR
                message = f'link down: {self.link.status.get("reason") or "process gone"}'
            elif values.get('link_require_signature') is False:
                level = max(level, DiagnosticStatus.WARN)
                message += '; signatures not required: the router ACL is the only guard'
        publish_diagnostics(self, self.pubs['diag'], diag_status(f'{self.NAME}: link', level,
                                                                message, values))

    def close(self) -> None:
        """Stop the link process."""
        if self.link is not None:
            self.link.close()


def main(args=None):
    return run_node(TeleopBridge, args)


if __name__ == '__main__':
    raise SystemExit(main())
