"""A deterministic co-simulation of the exo leader, teleop_bridge and remote_sim (no DDS).

The nodes' own callbacks run on a simulated clock: per 1 ms step the exoskeleton plant
(frictionless, gravity compensated, pushed by a virtual hand spring towards a point past
the wall) publishes its joint state to the bridge, the bridge's pose goes to remote_sim
(which delays it), remote_sim's wrench comes back (delayed) to the bridge, and the bridge's
feedback torque drives the plant.
"""

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.parameter import Parameter

from exo_teleop.core.friction import FrictionParams
from exo_teleop.core.plant import Plant, PlantParams
from exo_teleop.nodes import remote_sim as remote_module
from exo_teleop.nodes import teleop_bridge as bridge_module
from exo_teleop.nodes.common import joint_state


class Clock:
    """Stands in for the nodes' clock (TopicNode.now_s) of the two node classes."""

    def __init__(self):
        self.t = 100.0

    def now_s(self, node=None):
        return self.t


def run_loop(monkeypatch, passivity: bool, delay_s: float = 0.025, duration_s: float = 4.0,
             release_s: float = 2.5, wall_k: float = 5000.0, k_h: float = 200.0,
             b_h: float = 2.0, push_m: float = 0.06, wall_m: float = 0.03) -> dict:
    clock = Clock()
    monkeypatch.setattr(remote_module.RemoteSim, 'now_s', lambda node: clock.t)
    monkeypatch.setattr(bridge_module.TeleopBridge, 'now_s', lambda node: clock.t)
    plant = Plant(PlantParams(friction=FrictionParams(coulomb_nm=(0.0,) * 4,
                                                      static_nm=(0.0,) * 4,
                                                      viscous_nm_s_rad=(0.0,) * 4)))
    plant.sense()
    p0 = plant.state.frame_pose('hand')[:3, 3].copy()
    direction = np.array([0.0, 0.0, -1.0])  # push the hand down into a floor
    wall_point = p0 + wall_m * direction
    bridge = bridge_module.TeleopBridge(parameter_overrides=[
        Parameter('passivity', value=passivity), Parameter('force_scale', value=1.0),
        Parameter('feedback_torque_limit_nm', value=20.0),
        Parameter('fade_up_s', value=0.01), Parameter('remote', value='graph')])
    remote = remote_module.RemoteSim(parameter_overrides=[
        Parameter('delay_s', value=delay_s), Parameter('rate_hz', value=1000.0),
        Parameter('wall_point_m', value=wall_point.tolist()),
        Parameter('wall_normal', value=direction.tolist()),
        Parameter('wall_stiffness_n_m', value=wall_k)])
    poses, wrenches, torques = [], [], []
    bridge.pubs['pose'].publish = poses.append
    bridge.pubs['torque'].publish = torques.append
    for name in ('joints', 'passivity'):
        bridge.pubs[name].publish = lambda msg: None
    remote.wrench_pub.publish = wrenches.append
    dt = 0.001
    n = int(round(duration_s / dt))
    out = {k: np.zeros(n) for k in ('t', 'depth', 'force', 'e_port', 'alpha')}
    tau_fb = np.zeros(4)
    e_port = 0.0
    for k in range(n):
        t = k * dt
        clock.t = 100.0 + t
        plant.sense()
        st = plant.state
        J = st.frame_jacobian('hand')[:3]
        p = st.frame_pose('hand')[:3, 3]
        v = J @ plant.qd
        target = p0 + push_m * direction
        f_h = k_h * (target - p) - b_h * v if t < release_s else np.zeros(3)
        stamp = Time(sec=1000 + int(t), nanosec=int(round((t % 1.0) * 1e9)) % 1_000_000_000)
        bridge._on_joint_state(joint_state(stamp, plant.q, plant.qd, [0.0] * 4))
        tau_fb = np.array(torques[-1].effort)
        while poses:
            remote._on_pose(poses.pop(0))
        remote._tick()
        while wrenches:
            bridge._on_wrench(wrenches.pop(0))
        # the felt force at the hand, from the torque: power into the leader port
        f_felt = np.linalg.lstsq(J.T, tau_fb, rcond=None)[0]
        e_port += -(f_felt @ v) * dt
        plant.step(st.g + tau_fb + J.T @ f_h, dt)
        out['t'][k] = t
        out['depth'][k] = float(direction @ (remote.robot.x - wall_point))
        out['force'][k] = float(np.linalg.norm(remote.robot.f_wall))
        out['e_port'][k] = e_port
        out['alpha'][k] = bridge.pc.alpha
    bridge.destroy_node()
    remote.destroy_node()
    return out
