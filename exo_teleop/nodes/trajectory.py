"""`trajectory`: the tracking study's circle (paper section III) as /exo/reference.

The hand point traces a circle (radius_m, period_s, radius ramped in over ramp_s) in the
exo_base y-z plane around its position at the home posture; the joint reference is its IK
(core/trajectory.py). The first /exo/joint_states sample starts it, and `~/start` restarts it
(the bringup calls it once the motors are enabled): from the posture of that moment the
reference moves to the circle's start over approach_s (quintic, at rest at both ends), then
follows the circle. Each later joint state gets the reference sample of its own stamp (so
the reference runs at the loop rate with no timer of its own), published with that stamp.
"""

import numpy as np
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..core.model import ExoModel
from ..core.tables import default_limits
from ..core.trajectory import ApproachThenCircle, CircleParams, JointReference
from .common import (
    ParameterError,
    declare,
    float_list,
    joint_state,
    read_joint_state,
    run_node,
    stamp_s,
)
from .intra import TopicNode

TABLE_DT_S = 0.001  # the IK table's step (samples in between use the nearest row)


class TrajectoryNode(TopicNode):
    """The trajectory node (see module docstring)."""

    NAME = 'trajectory'

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        try:
            params = CircleParams(
                radius_m=declare(self, 'radius_m', 0.05, 'circle radius [m]', read_only=True,
                                 min_value=0.0, max_value=0.3),
                period_s=declare(self, 'period_s', 4.0, 'circle period [s]', read_only=True,
                                 min_value=0.1),
                ramp_s=declare(self, 'ramp_s', 1.0, 'radius ramp-in time [s]', read_only=True,
                               min_value=0.0),
                q_home_rad=tuple(float_list(self, 'q_home_rad',
                                            default_limits().q_home_rad.tolist(),
                                            'posture at the circle centre [rad]',
                                            read_only=True)))
        except ValueError as err:
            raise ParameterError(str(err)) from err
        self.approach_s = declare(self, 'approach_s', 2.0,
                                  'move from the start posture to the circle [s]',
                                  read_only=True, min_value=0.0)
        self.table = JointReference.circle(ExoModel(), params, TABLE_DT_S)
        self.path = None
        self.t0 = None
        self.rejected = 0
        self.ref_pub = self.create_publisher(JointState, '/exo/reference', 10)
        self.create_subscription(JointState, '/exo/joint_states', self._on_joint_state, 10)
        self.create_service(Trigger, '~/start', self._on_start)
        self.get_logger().info(f'circle r {params.radius_m:g} m, T {params.period_s:g} s; '
                               'starts at the first joint state')

    def start(self) -> str:
        """What ~/start does: the next joint state starts the approach from where the arm
        is. Returns the message."""
        self.path = None
        return 'restarting from the next joint state'

    def _on_start(self, request, response):
        response.success, response.message = True, self.start()
        return response

    def _on_joint_state(self, msg: JointState) -> None:
        t = stamp_s(msg)
        if self.path is None:
            read = read_joint_state(self, msg, '/exo/joint_states', 'position')
            if read is None:
                self.rejected += 1
                return
            q_start = read[0]
            self.path = ApproachThenCircle(self.table, q_start, self.approach_s)
            self.t0 = t
            self.get_logger().info(f'started from {np.round(q_start, 3).tolist()} rad')
        q_ref, qd_ref = self.path.sample(t - self.t0)
        self.ref_pub.publish(joint_state(msg.header.stamp, position=q_ref, velocity=qd_ref))

    def close(self) -> None:
        """Nothing to release."""


def main(args=None):
    return run_node(TrajectoryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
