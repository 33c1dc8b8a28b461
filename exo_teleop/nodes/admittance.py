"""`admittance`: the compliant joint reference of paper eq. (6) -> /exo/reference.

    M_d e'' + D_d e' + K_d e = tau_ext,   e = q_ref - q_0

Each /exo/external_torque sample (the human's torque from the F/T sensors, via the observer)
advances the model by the time since the previous sample and publishes /exo/reference
(position q_ref [rad], velocity q_ref' [rad/s]) with the same stamp. q_ref is clamped to the
joint limits and q_ref' to the speed limit (config/exo_tables.yaml).

`~/enable` starts the model at rest at the measured posture (anchor q_0 = that posture when
anchor_at_enable, else anchor_rad); `~/disable` stops publishing, so the controller, without a
fresh reference, fades to zero torque (the paper's "controller deactivated"). With no
external torque (F/T stale) nothing is published either. M_d, D_d > 0 and K_d >= 0 can be
changed at run time; the reference continues from where it is.
"""

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..core.admittance import Admittance, AdmittanceParams
from ..core.tables import default_limits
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

MAX_DT_S = 0.05  # a longer gap between samples is integrated as this
MODEL_PARAMETERS = {'inertia_kgm2': True, 'damping_nm_s_rad': True,  # name: must be > 0
                    'stiffness_nm_rad': False}  # (else >= 0)


class AdmittanceNode(TopicNode):
    """The admittance node (see module docstring)."""

    NAME = 'admittance'

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        defaults = AdmittanceParams()
        self.model = {name: float_list(self, name, list(getattr(defaults, name)),
                                       f'{name} per joint (eq. 6)', min_value=0.0,
                                       strict=strict)
                      for name, strict in MODEL_PARAMETERS.items()}
        limits = default_limits()
        self.anchor_rad = float_list(self, 'anchor_rad', limits.q_home_rad.tolist(),
                                     'anchor posture q_0 [rad] (when not anchor_at_enable)')
        self.anchor_at_enable = declare(self, 'anchor_at_enable', True,
                                        'q_0 = the posture at ~/enable')
        enable_on_start = declare(self, 'enable_on_start', True,
                                  'enable at the first joint state', read_only=True)
        self.limits = limits
        self.admittance = Admittance(self._params(self.model))
        self.enabled = False
        self._enable_pending = enable_on_start
        self.q_now = None
        self._last_stamp = None
        self.rejected = {'joint_states': 0, 'external_torque': 0}
        self.published = 0
        self.ref_pub = self.create_publisher(JointState, '/exo/reference', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', diagnostics_qos())
        self.create_subscription(JointState, '/exo/joint_states', self._on_joint_state, 10)
        self.create_subscription(JointState, '/exo/external_torque', self._on_external, 10)
        self.create_service(Trigger, '~/enable', self._on_enable)
        self.create_service(Trigger, '~/disable', self._on_disable)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.create_timer(1.0, self._publish_diagnostics)

    def _params(self, model: dict) -> AdmittanceParams:
        return AdmittanceParams(inertia_kgm2=tuple(model['inertia_kgm2']),
                                damping_nm_s_rad=tuple(model['damping_nm_s_rad']),
                                stiffness_nm_rad=tuple(model['stiffness_nm_rad']),
                                limits=self.limits)

    # -- enable / disable -----------------------------------------------------------------
    def enable(self) -> str:
        """Start at rest at the measured posture; returns what was done (or raises)."""
        if self.q_now is None:
            raise RuntimeError('no /exo/joint_states yet')
        anchor = self.q_now if self.anchor_at_enable else np.array(self.anchor_rad)
        self.admittance.reset(self.q_now, anchor)
        self._last_stamp = None
        self.enabled = True
        return f'enabled at {np.round(self.q_now, 3).tolist()} rad'

    def _on_enable(self, request, response):
        try:
            response.message = self.enable()
            response.success = True
        except RuntimeError as err:
            response.success, response.message = False, str(err)
        self.get_logger().info(f'enable: {response.message}')
        return response

    def disable(self) -> str:
        """What ~/disable does: no reference published from now on. Returns the message."""
        self.enabled = False
        self._enable_pending = False
        self.get_logger().info('disabled')
        return 'disabled: no reference published'

    def _on_disable(self, request, response):
        response.success, response.message = True, self.disable()
        return response

    # -- inputs ---------------------------------------------------------------------------
    def _on_joint_state(self, msg: JointState) -> None:
        read = read_joint_state(self, msg, '/exo/joint_states', 'position')
        if read is None:
            self.rejected['joint_states'] += 1
            return
        self.q_now = read[0]
        if self._enable_pending:
            self._enable_pending = False
            self.get_logger().info(self.enable())

    def _on_external(self, msg: JointState) -> None:
        read = read_joint_state(self, msg, '/exo/external_torque', 'effort')
        if read is None:
            self.rejected['external_torque'] += 1
            return
        tau_ext = read[0]
        if not self.enabled:
            return
        t = stamp_s(msg)
        if self._last_stamp is not None and t <= self._last_stamp:
            return
        dt = 0.0 if self._last_stamp is None else min(t - self._last_stamp, MAX_DT_S)
        self._last_stamp = t
        q_ref, qd_ref = self.admittance.step(tau_ext, dt)
        self.ref_pub.publish(joint_state(msg.header.stamp, position=q_ref, velocity=qd_ref))
        self.published += 1

    # -- parameters and diagnostics -------------------------------------------------------
    def _on_parameters(self, params):
        changes = {p.name: p.value for p in params}
        model = dict(self.model)
        try:
            for name, strict in MODEL_PARAMETERS.items():
                if name in changes:
                    check_float_list(name, changes[name], min_value=0.0, strict=strict)
                    model[name] = list(changes[name])
            if 'anchor_rad' in changes:
                check_float_list('anchor_rad', changes['anchor_rad'])
        except ParameterError as err:
            return reject(str(err))
        if model != self.model:
            old = self.admittance
            self.admittance = Admittance(self._params(model))
            self.admittance.set_state(old.q_ref, old.qd_ref, old.q_anchor)
            self.model = model
        if 'anchor_rad' in changes:
            self.anchor_rad = list(changes['anchor_rad'])
        if 'anchor_at_enable' in changes:
            self.anchor_at_enable = changes['anchor_at_enable']
        return accept()

    def _publish_diagnostics(self) -> None:
        level = DiagnosticStatus.OK if self.enabled else DiagnosticStatus.WARN
        values = {'enabled': self.enabled, 'published': self.published,
                  **{f'rejected_{k}': v for k, v in self.rejected.items()}}
        publish_diagnostics(self, self.diag_pub, diag_status(
            f'{self.NAME}: model', level, 'enabled' if self.enabled else 'disabled', values))

    def close(self) -> None:
        """Nothing to release."""


def main(args=None):
    return run_node(AdmittanceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
