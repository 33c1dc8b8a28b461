"""`controller`: joint torque command from the reference, the state and the friction estimate.

On every /exo/joint_states sample it computes the torque of `mode` (zero | pd | pd_mo | rbf,
core/controllers.py), adds /teleop/feedback_torque when fresh, saturates at torque_limit_nm
and publishes /exo/command (in rbf mode also /exo/controller/rbf: the learnt term W phi, its
friction estimate), stamped with the joint-state stamp it answers (so the driver can
measure the loop latency): effort = the torque; position / velocity = q_ref / q_ref' while a
reference is tracked (empty in `zero` mode and without a reference). A driver with
damping_nm_s_rad > 0 runs that damping in the motors towards this velocity; then set this
node's kd_nm_s_rad to 0 (config/demo.yaml does).

Inputs and what happens when they are missing:
- /exo/reference (position = q_ref, velocity = q_ref'; empty velocity = 0): a wrong joint
  name, a short array or a non-finite value is rejected and counted, never used. With no
  fresh reference (reference_timeout_s) every mode except `zero` ramps to zero torque.
- /exo/observer/friction (pd_mo's feed-forward): zero when stale.
- /teleop/feedback_torque: added in every mode while fresh, zero when stale.
Switching `mode` at run time, or losing / regaining the reference, is bumpless: the old
output fades into the new one over blend_s (core/blend.py).
A jog (core/jog.py; `exo-teleop ctl jog`): setting jog_joint, jog_torque_nm and jog_for_s
together adds jog_torque_nm on that joint for jog_for_s (at most 2 s, |torque| within
torque_limit_nm: refused otherwise), then stops by itself.
"""


import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState

from ..core.blend import TorqueBlend
from ..core.controllers import (
    FRICTION_FF_SPEED_RAD_S,
    MODES,
    PDParams,
    RBFController,
    RBFParams,
    make_controller,
)
from ..core.jog import Jog, jog_refusal
from ..core.model import ExoModel, ModelParams
from ..core.safety import ON_SCHEDULE_FRACTION, OnScheduleAge
from ..core.tables import JOINT_NAMES, N_JOINTS
from .broadcast import diagnostics_qos
from .common import (
    ParameterError,
    accept,
    check_float_list,
    declare,
    diag_status,
    float_list,
    joint_state,
    publish_diagnostics,
    read_joint_state,
    reject,
    run_node,
    stamp_s,
)
from .intra import TopicNode

MAX_DT_S = 0.05  # a longer gap between samples is integrated as this (RBF adaptation)


class Latest:
    """The newest valid vector(s) of one input topic and its age in the controller's
    on-schedule time (core.safety.OnScheduleAge; a stall of the controller's own host adds
    at most timeout x ON_SCHEDULE_FRACTION per sample, so it does not fade out the torque)."""

    def __init__(self):
        self.values = None
        self.age = OnScheduleAge(max_step_s=1.0)
        self.rejected = 0

    def heard(self, values, now_s: float) -> None:
        self.values = values
        self.age.heard(now_s)

    def fresh(self, now_s: float, timeout_s: float) -> bool:
        """True if a valid message arrived within timeout_s of on-schedule time."""
        self.age.max_step_s = ON_SCHEDULE_FRACTION * timeout_s
        return self.values is not None and self.age.fresh(now_s, timeout_s)


class ControllerNode(TopicNode):
    """The controller node (see module docstring)."""

    NAME = 'controller'

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        self.mode = declare(self, 'mode', 'pd_mo', f'controller: {" | ".join(MODES)}')
        if self.mode not in MODES:
            raise ParameterError(f'mode: must be one of {MODES}, got {self.mode!r}')
        kp = float_list(self, 'kp_nm_rad', [50.0] * 4, 'Kp per joint [N m/rad]', min_value=0.0)
        kd = float_list(self, 'kd_nm_s_rad', [20.0] * 4, 'Kd per joint [N m s/rad]',
                        min_value=0.0)
        limit = declare(self, 'torque_limit_nm', 20.0, 'output saturation [N m]',
                        min_value=1e-3, max_value=1e3)
        gravity = float_list(self, 'gravity_m_s2', [0.0, 0.0, -9.81], 'gravity in exo_base',
                             length=3, read_only=True)
        self.friction_ff_speed_rad_s = declare(
            self, 'friction_ff_speed_rad_s', FRICTION_FF_SPEED_RAD_S,
            'pd_mo: the friction feed-forward fades in with the reference\'s speed, full above '
            'this (0: always full) [rad/s]', read_only=True, min_value=0.0, max_value=10.0)
        rbf = RBFParams(
            n_centres=declare(self, 'rbf.n_centres', 50, 'RBF centres (paper: 50 on hardware)',
                              read_only=True, min_value=1, max_value=10000),
            width=declare(self, 'rbf.width', 1.2, 'RBF width b', read_only=True,
                          min_value=1e-6),
            lam_per_s=declare(self, 'rbf.lambda_per_s', 20.0, 'lambda of s = e\' + lambda e',
                              read_only=True, min_value=0.0),
            learning_rate=declare(self, 'rbf.learning_rate', 20.0, 'beta', read_only=True,
                                  min_value=0.0),
            seed=declare(self, 'rbf.seed', 0, 'seed of the centres and W(0)', read_only=True),
            weight_norm_max_nm=declare(self, 'rbf.weight_norm_max_nm', 100.0,
                                       'projection radius of ||W||_F', read_only=True,
                                       min_value=1e-6))
        self.blend_s = declare(self, 'blend_s', 0.2, 'bumpless transfer time [s]',
                               min_value=0.0, max_value=10.0)
        self.timeouts_s = {
            name: declare(self, f'{name}_timeout_s', 0.05, f'older {name} -> unused [s]',
                          min_value=1e-4, max_value=10.0)
            for name in ('reference', 'friction', 'feedback')}
        self.rbf_params = rbf
        # a jog: set together (one set_parameters call); jog_for_s > 0 starts it
        for name, default, text in (('jog_joint', '', 'the joint to jog (ctl jog)'),
                                    ('jog_torque_nm', 0.0, 'the jog\'s torque [N m]'),
                                    ('jog_for_s', 0.0, 'the jog\'s duration; > 0 starts it [s]')):
            declare(self, name, default, text)
        self.jog = Jog(N_JOINTS)
        self.state = ExoModel(ModelParams(gravity_m_s2=tuple(gravity))).state()
        self.controllers = self._make_controllers(kp, kd, limit)
        self.blend = TorqueBlend(self.blend_s)
        self.inputs = {name: Latest() for name in ('reference', 'friction', 'feedback')}
        self.rejected_joint_states = 0
        self.samples = 0
        self.friction_fresh = False  # at the newest sample (pd_mo's feed-forward)
        self.friction_stale_samples = 0
        self.active_source = None  # 'mode' or 'none' (no reference): a change blends
        self._last_stamp = None
        self._tau = np.zeros(N_JOINTS)
        self.command_pub = self.create_publisher(JointState, '/exo/command', 10)
        # rbf mode: the learnt term W phi [N m] (its friction estimate, paper Fig. 7)
        self.rbf_pub = self.create_publisher(JointState, '/exo/controller/rbf', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', diagnostics_qos())
        self.create_subscription(JointState, '/exo/reference', self._on_reference, 10)
        self.create_subscription(JointState, '/exo/observer/friction',
                                 lambda m: self._on_effort('friction', m), 10)
        self.create_subscription(JointState, '/teleop/feedback_torque',
                                 lambda m: self._on_effort('feedback', m), 10)
        self.create_subscription(JointState, '/exo/joint_states', self._on_joint_state, 10)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f'mode {self.mode}, limit {limit:g} N m')

    def _make_controllers(self, kp, kd, limit: float) -> dict:
        pd = PDParams(kp_nm_rad=tuple(kp), kd_nm_s_rad=tuple(kd), torque_limit_nm=limit,
                      friction_ff_speed_rad_s=self.friction_ff_speed_rad_s)
        made = {mode: make_controller(mode, pd, self.rbf_params) for mode in MODES}
        old = getattr(self, 'controllers', None)
        if old is not None:  # keep what the RBF has learnt
            made['rbf'].W[:] = old['rbf'].W
        self.torque_limit_nm = limit
        return made

    # -- inputs -------------------------------------------------------------------------
    def _on_reference(self, msg: JointState) -> None:
        slot = self.inputs['reference']
        read = read_joint_state(self, msg, '/exo/reference', 'position', 'velocity',
                                optional=('velocity',))
        if read is None:
            slot.rejected += 1
            return
        slot.heard(read, self.now_s())

    def _on_effort(self, name: str, msg: JointState) -> None:
        slot = self.inputs[name]
        read = read_joint_state(self, msg, name, 'effort')
        if read is None:
            slot.rejected += 1
            return
        slot.heard(read[0], self.now_s())

    def _on_joint_state(self, msg: JointState) -> None:
        read = read_joint_state(self, msg, '/exo/joint_states', 'position', 'velocity')
        if read is None:
            self.rejected_joint_states += 1
            return
        q, qd = read
        t = stamp_s(msg)
        dt = 0.0 if self._last_stamp is None else min(max(t - self._last_stamp, 0.0), MAX_DT_S)
        self._last_stamp = t
        tau = self.compute(q, qd, dt, self.now_s())
        self.samples += 1
        tracking = self.active_source not in ('none', 'zero')
        q_ref, qd_ref = self.inputs['reference'].values if tracking else (None, None)
        self.command_pub.publish(joint_state(msg.header.stamp, q_ref, qd_ref, tau))
        if self.mode == 'rbf' and tracking:
            self.rbf_pub.publish(joint_state(msg.header.stamp,
                                             effort=self.controllers['rbf'].tau_rbf))

    # -- the control law ------------------------------------------------------------------
    def compute(self, q: np.ndarray, qd: np.ndarray, dt: float, now_s: float) -> np.ndarray:
        """Saturated motor torque [N m] for this sample (the module docstring's rules)."""
        ref, fric, feedback = (self.inputs[n] for n in ('reference', 'friction', 'feedback'))
        has_ref = self.mode == 'zero' or ref.fresh(now_s, self.timeouts_s['reference'])
        source = self.mode if has_ref else 'none'
        if source != self.active_source:
            if self.active_source is not None:
                self.blend.switch()
                self.get_logger().info(f'torque source {self.active_source} -> {source}')
            self.active_source = source
        if has_ref and self.mode != 'zero':
            q_ref, qd_ref = ref.values
            self.friction_fresh = fric.fresh(now_s, self.timeouts_s['friction'])
            if self.mode == 'pd_mo' and not self.friction_fresh:
                self.friction_stale_samples += 1
            tau_f_hat = fric.values if self.friction_fresh else np.zeros(N_JOINTS)
            self.state.update(q, qd, coriolis=False)
            tau_mode = self.controllers[self.mode].step(q, qd, q_ref, qd_ref, self.state.g,
                                                        tau_f_hat, dt)
        else:
            tau_mode = np.zeros(N_JOINTS)
        tau = self.blend.step(tau_mode, dt) + (
            feedback.values if feedback.fresh(now_s, self.timeouts_s['feedback']) else 0.0)
        tau += self.jog.torque(now_s)
        np.clip(tau, -self.torque_limit_nm, self.torque_limit_nm, out=self._tau)
        return self._tau

    # -- parameters and diagnostics -------------------------------------------------------
    def _on_parameters(self, params):
        changes = {p.name: p.value for p in params}
        if 'mode' in changes and changes['mode'] not in MODES:
            return reject(f'mode: must be one of {MODES}, got {changes["mode"]!r}')
        try:
            for name in ('kp_nm_rad', 'kd_nm_s_rad'):
                if name in changes:
                    check_float_list(name, changes[name], min_value=0.0)
        except ParameterError as err:
            return reject(str(err))
        if {'kp_nm_rad', 'kd_nm_s_rad', 'torque_limit_nm'} & changes.keys():
            current = {n: self.get_parameter(n).value
                       for n in ('kp_nm_rad', 'kd_nm_s_rad', 'torque_limit_nm')}
            current.update({k: v for k, v in changes.items() if k in current})
            self.controllers = self._make_controllers(
                list(current['kp_nm_rad']), list(current['kd_nm_s_rad']),
                current['torque_limit_nm'])
            self.blend.switch()
        if 'mode' in changes and changes['mode'] != self.mode:
            self.get_logger().info(f'mode {self.mode} -> {changes["mode"]}')
            self.mode = changes['mode']
        if changes.get('jog_for_s', 0.0) > 0.0:
            jog = {n: changes.get(n, self.get_parameter(n).value)
                   for n in ('jog_joint', 'jog_torque_nm', 'jog_for_s')}
            refusal = jog_refusal(jog['jog_joint'], jog['jog_torque_nm'], jog['jog_for_s'],
                                  self.torque_limit_nm, JOINT_NAMES)
            if refusal:
                return reject(refusal)
            self.jog.start(JOINT_NAMES.index(jog['jog_joint']), jog['jog_torque_nm'],
                           jog['jog_for_s'], self.now_s())
            self.get_logger().info(f'jog {jog["jog_joint"]}: {jog["jog_torque_nm"]:g} N m '
                                   f'for {jog["jog_for_s"]:g} s')
        if 'blend_s' in changes:
            self.blend.blend_s = self.blend_s = changes['blend_s']
        for name in self.timeouts_s:
            if f'{name}_timeout_s' in changes:
                self.timeouts_s[name] = changes[f'{name}_timeout_s']
        return accept()

    def _publish_diagnostics(self) -> None:
        ref_ok = self.active_source != 'none'
        level = DiagnosticStatus.OK if ref_ok and self.samples else DiagnosticStatus.WARN
        message = (f'mode {self.mode}' if ref_ok else
                   f'mode {self.mode}: no fresh /exo/reference, zero torque')
        if ref_ok and self.mode == 'pd_mo' and not self.friction_fresh:
            level = DiagnosticStatus.WARN
            message = f'mode {self.mode}: no fresh /exo/observer/friction, no feed-forward'
        if not self.samples:
            message = 'no joint states'
        values = {'mode': self.mode, 'samples': self.samples,
                  'rejected_joint_states': self.rejected_joint_states,
                  'friction_stale_samples': self.friction_stale_samples}
        values.update({f'rejected_{n}': s.rejected for n, s in self.inputs.items()})
        rbf = self.controllers['rbf']
        if isinstance(rbf, RBFController):
            values['rbf_weight_norm_nm'] = float(np.linalg.norm(rbf.W))
        publish_diagnostics(self, self.diag_pub,
                            diag_status(f'{self.NAME}: control', level, message, values))

    def close(self) -> None:
        """Nothing to release."""


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

