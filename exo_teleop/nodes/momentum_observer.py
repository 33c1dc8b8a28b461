"""`momentum_observer`: residual, friction estimate and F/T external torque (paper eq. 2-4).

On every /exo/joint_states sample (q, q', measured motor torque in effort):
- /exo/observer/disturbance: r, the estimate of tau_d = tau_ext - tau_f [N m] (always).
- /exo/external_torque: tau_ext_FT = J_elbow^T w_elbow + J_hand^T w_hand [N m] (eq. 4).
- /exo/observer/friction: tau_f_hat = tau_ext_FT - r [N m].
The last two only while both wrenches are fresh (wrench_timeout_s): a stale F/T sensor stops
them, so the controller drops the friction feed-forward and the admittance holds still.
All three are JointState efforts stamped with the joint-state stamp they belong to.

Wrenches (/exo/ft/elbow, /exo/ft/hand) are in their sensor frames (elbow_ft, hand_ft) and
are what the arm applies on the exoskeleton; another frame_id or a non-finite value is
rejected and counted. dt is taken from the joint-state stamps: a sample that is not newer
is dropped and counted; a gap over max_gap_s restarts the observer (counted).
"""

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from ..core.model import ExoModel, ModelParams
from ..core.observer import MomentumObserver, ObserverParams
from ..core.safety import ON_SCHEDULE_FRACTION, OnScheduleAge
from ..core.tables import SENSOR_FRAME_OF as SENSOR_FRAMES
from .broadcast import diagnostics_qos
from .common import (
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


def wrench_vector(msg: WrenchStamped, frame_id: str) -> list[float]:
    """[fx, fy, fz, mx, my, mz] of a wrench in `frame_id`; ValueError naming the problem."""
    if msg.header.frame_id != frame_id:
        raise ValueError(f'frame_id {msg.header.frame_id!r}, expected {frame_id!r}')
    f, m = msg.wrench.force, msg.wrench.torque
    values = [f.x, f.y, f.z, m.x, m.y, m.z]
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f'non-finite wrench {values}')
    return values


class MomentumObserverNode(TopicNode):
    """The observer node (see module docstring)."""

    NAME = 'momentum_observer'

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        gain = float_list(self, 'gain_per_s', [15.0] * 4, 'K_I per joint [1/s] (Table IV)',
                          min_value=0.0, strict=True, read_only=True)
        armature = float_list(self, 'armature_kgm2', [0.05] * 4,
                              'reflected actuator inertia added to M [kg m^2]', min_value=0.0,
                              read_only=True)
        gravity = float_list(self, 'gravity_m_s2', [0.0, 0.0, -9.81], 'gravity in exo_base',
                             length=3, read_only=True)
        self.coriolis = declare(self, 'coriolis', True, 'use C^T q\' (else zero)',
                                read_only=True)
        self.wrench_timeout_s = declare(self, 'wrench_timeout_s', 0.05,
                                        'older wrench -> stale [s]', min_value=1e-4)
        self.max_gap_s = declare(self, 'max_gap_s', 0.1,
                                 'joint-state gap that restarts the observer [s]', min_value=1e-4)
        exo = ExoModel(ModelParams(gravity_m_s2=tuple(gravity), armature_kgm2=tuple(armature)))
        self.state = exo.state()
        self.observer = MomentumObserver(ObserverParams(gain_per_s=tuple(gain)))
        self.wrench = {name: [0.0] * 6 for name in SENSOR_FRAMES}
        # each wrench's age in this node's on-schedule time (core.safety.OnScheduleAge): a stall
        # of this node's host alone does not make the sensors stale
        self.wrench_age = {name: OnScheduleAge(ON_SCHEDULE_FRACTION * self.wrench_timeout_s)
                           for name in SENSOR_FRAMES}
        self.stale = list(SENSOR_FRAMES)  # as judged at the newest joint state
        self.counts = {'samples': 0, 'rejected_joint_states': 0, 'not_newer': 0, 'restarts': 0,
                       'rejected_wrenches': 0, 'stale_samples': 0}
        self._last_stamp = None
        self._last_effort = np.zeros(4)
        self.pub_r = self.create_publisher(JointState, '/exo/observer/disturbance', 10)
        self.pub_ext = self.create_publisher(JointState, '/exo/external_torque', 10)
        self.pub_fric = self.create_publisher(JointState, '/exo/observer/friction', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', diagnostics_qos())
        for name in SENSOR_FRAMES:
            self.create_subscription(WrenchStamped, f'/exo/ft/{name}',
                                     lambda msg, n=name: self._on_wrench(n, msg), 10)
        self.create_subscription(JointState, '/exo/joint_states', self._on_joint_state, 10)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.create_timer(1.0, self._publish_diagnostics)

    def _on_parameters(self, params):
        """The two timeouts change at run time (their ranges are checked by rclpy first)."""
        for p in params:
            if p.name in ('wrench_timeout_s', 'max_gap_s'):
                setattr(self, p.name, p.value)
            if p.name == 'wrench_timeout_s':
                for age in self.wrench_age.values():
                    age.max_step_s = ON_SCHEDULE_FRACTION * p.value
        return accept()

    def _on_wrench(self, name: str, msg: WrenchStamped) -> None:
        try:
            self.wrench[name] = wrench_vector(msg, SENSOR_FRAMES[name])
        except ValueError as err:
            self.counts['rejected_wrenches'] += 1
            self.get_logger().warn(f'/exo/ft/{name} rejected: {err}', throttle_duration_sec=1.0)
            return
        self.wrench_age[name].heard(self.now_s())

    def _on_joint_state(self, msg: JointState) -> None:
        read = read_joint_state(self, msg, '/exo/joint_states', 'position', 'velocity',
                                'effort')
        if read is None:
            self.counts['rejected_joint_states'] += 1
            return
        q, qd, effort = read
        t = stamp_s(msg)
        if self._last_stamp is not None and t <= self._last_stamp:
            self.counts['not_newer'] += 1
            return
        dt = 0.0 if self._last_stamp is None else t - self._last_stamp
        if dt > self.max_gap_s:
            self.observer.reset()
            self.counts['restarts'] += 1
        self._last_stamp = t
        st = self.state.update(q, qd, self.coriolis)
        now = self.now_s()
        self.stale = [n for n in SENSOR_FRAMES
                      if not self.wrench_age[n].fresh(now, self.wrench_timeout_s)]
        fresh = not self.stale
        tau_ext = (st.sensor_torque(self.wrench['elbow'], self.wrench['hand']) if fresh
                   else np.zeros(4))
        # the torque applied since the previous sample is the one measured at that sample
        r = self.observer.step(qd, self._last_effort, st.M, st.CTqd, st.g, tau_ext, dt)
        self._last_effort = effort
        self.counts['samples'] += 1
        self.pub_r.publish(joint_state(msg.header.stamp, effort=r))
        if fresh:
            self.pub_ext.publish(joint_state(msg.header.stamp, effort=tau_ext))
            self.pub_fric.publish(joint_state(msg.header.stamp,
                                              effort=self.observer.tau_f_hat))
        else:
            self.counts['stale_samples'] += 1

    def _publish_diagnostics(self) -> None:
        stale = self.stale
        level = DiagnosticStatus.WARN if stale or self.counts['samples'] == 0 else \
            DiagnosticStatus.OK
        message = (f'wrench stale: {", ".join(stale)} (no external torque, no friction)'
                   if stale else 'ok') if self.counts['samples'] else 'no joint states'
        publish_diagnostics(self, self.diag_pub,
                            diag_status(f'{self.NAME}: observer', level, message, self.counts))

    def close(self) -> None:
        """Nothing to release."""


def main(args=None):
    return run_node(MomentumObserverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

