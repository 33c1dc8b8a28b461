"""A delayed wall contact in real time, through real link processes: this process plays a
frictionless, gravity-compensated exoskeleton pushed by a soft hand (a spring towards a point
past the wall, as test/nodes/teleop_loop.py does in simulated time), publishing
/exo/joint_states at RATE_HZ and applying /teleop/feedback_torque; teleop_bridge and
remote_sim run as processes, joined by the DDS link (the delay and stalls remote_sim's own:
delay_s, stall_prob) or by the Zenoh link through a router and the TCP relay (link/relay.py,
the same model on the TCP stream) on 127.0.0.1. Returns the
contact force the follower reported (the wall's, |f| of /teleop/follower/wrench).

Everything runs at the real-time priorities of `bringup --teleop`: the plant and the bridge
at the loop's, the bridge's link at its own, remote_sim, the router and the relay (the other
site and the network between) below them. At normal scheduling the 2 cores' load decides
the result: a starved plant integrates late against old feedback, and the contact rings
harder for the path with more processes on it, whatever the link does."""

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

RATE_HZ = 500.0
WALL_K = 8000.0  # [N/m]
LOOP_PRIORITY = 50  # the plant and the bridge: the loop's SCHED_FIFO (bringup)
STALL_MS = 40.0  # a stalled message (DDS: remote_sim's) or chunk (Zenoh: the relay's) [ms]
TOUCH_N = 1.0  # a follower wrench above this is contact [N]
CATCH_UP_S = 0.01  # the plant steps lost time up to this quickly; beyond, it waits with the host


def _hand_plant():
    from exo_teleop.core.friction import FrictionParams
    from exo_teleop.core.plant import Plant, PlantParams
    plant = Plant(PlantParams(friction=FrictionParams(coulomb_nm=(0.0,) * 4,
                                                      static_nm=(0.0,) * 4,
                                                      viscous_nm_s_rad=(0.0,) * 4)))
    plant.sense()
    return plant


def _free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class LoopPriority:
    """SCHED_FIFO LOOP_PRIORITY for the calling thread (and the threads it starts) and this
    process's DDS threads, until undo(); left normal where refused."""

    def __init__(self):
        from exo_teleop.realtime import promote_dds_threads, try_promote_thread
        self.errors = []
        try_promote_thread(LOOP_PRIORITY, self.errors)
        promote_dds_threads(LOOP_PRIORITY, self.errors)

    def undo(self) -> None:
        normal = os.sched_param(0)
        for task in os.listdir('/proc/self/task'):
            try:
                if os.sched_getscheduler(int(task)) == os.SCHED_FIFO:
                    os.sched_setscheduler(int(task), os.SCHED_OTHER, normal)
            except OSError:
                pass


def start_processes(link: str, passivity: bool, wall_point, direction, tmp: Path,
                    delay_ms: float, stall_prob: float, seed: int) -> list:
    from exo_teleop.realtime import fifo_preexec
    from exo_teleop.tools.bringup import REMOTE_SIM_PRIORITY, ROUTER_PRIORITY
    py = [sys.executable, '-m']
    domain = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    follower_env = dict(os.environ, ROS_DOMAIN_ID=str((domain + 1) % 233))
    sim = ['--ros-args', '-p', f'wall_point_m:={list(wall_point)}', '-p',
           f'wall_normal:={list(direction)}', '-p', f'wall_stiffness_n_m:={WALL_K}',
           '-p', 'rate_hz:=1000.0']
    bridge = ['--ros-args', '-p', f'passivity:={str(passivity).lower()}',
              '-p', 'force_scale:=1.0', '-p', 'feedback_torque_limit_nm:=20.0',
              '-p', 'fade_up_s:=0.01', '-p', 'link_timeout_s:=0.3']
    quiet = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL}
    remote = dict(quiet, preexec_fn=fifo_preexec(REMOTE_SIM_PRIORITY))
    procs = []
    if link == 'dds':
        sim += ['-p', f'delay_s:={delay_ms / 1e3}', '-p', f'stall_prob:={stall_prob}',
                '-p', f'stall_ms:={STALL_MS}', '-p', f'seed:={seed}']
        bridge += ['-p', f'remote_domain_id:={(domain + 1) % 233}',
                   '-p', 'remote_discovery_range:=LOCALHOST']
    else:
        from exo_teleop.link import deploy
        router_port, relay_port = _free_port(), _free_port()
        d = deploy.make_deployment(tmp / 'site', [f'tls/127.0.0.1:{router_port}'],
                                   ['127.0.0.1'])
        deploy.write_config('leader', d / 'leader.json5', f'tls/127.0.0.1:{relay_port}')
        procs.append(subprocess.Popen(py + ['exo_teleop.tools.cli', 'link', 'router',
                                            '--config', str(d / 'router.json5')],
                                      **dict(remote, preexec_fn=fifo_preexec(ROUTER_PRIORITY))))
        procs.append(subprocess.Popen(py + [
            'exo_teleop.link.relay', '--listen', f'127.0.0.1:{relay_port}', '--upstream',
            f'127.0.0.1:{router_port}', '--delay-ms', str(delay_ms), '--jitter-ms', '1',
            '--stall-prob', str(stall_prob), '--stall-ms', str(STALL_MS), '--seed', str(seed)],
            **remote))
        sim += ['-p', 'remote:=zenoh', '-p', f'zenoh_config:={d / "follower.json5"}']
        bridge += ['-p', 'remote:=zenoh', '-p', f'zenoh_config:={d / "leader.json5"}']
    procs.append(subprocess.Popen(py + ['exo_teleop.nodes.remote_sim', *sim], env=follower_env,
                                  **remote))
    procs.append(subprocess.Popen(py + ['exo_teleop.nodes.teleop_bridge', *bridge], **quiet,
                                  preexec_fn=fifo_preexec(LOOP_PRIORITY)))
    return procs


def run_contact(link: str, passivity: bool, delay_ms: float = 50.0, stall_prob: float = 0.0,
                seed: int = 1, push_s: float = 6.0, k_h: float = 200.0, b_h: float = 2.0,
                push_m: float = 0.06, wall_m: float = 0.03) -> dict:
    """One contact: settle, push the hand towards push_m past its start (the wall wall_m
    away) for push_s, release; the follower's contact force [N] over time."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from exo_teleop.nodes.common import joint_state
    plant = _hand_plant()
    p0 = plant.state.frame_pose('hand')[:3, 3].copy()
    direction = np.array([0.0, 0.0, -1.0])
    wall_point = (p0 + wall_m * direction).tolist()
    with tempfile.TemporaryDirectory(prefix='contact_') as tmp:
        procs = start_processes(link, passivity, wall_point, direction.tolist(), Path(tmp),
                                delay_ms, stall_prob, seed)
        node = rclpy.create_node(f'contact_{link}')
        feedback = {'tau': np.zeros(4), 'n': 0}
        forces = []

        def on_torque(msg):
            feedback['tau'] = np.array(msg.effort)
            feedback['n'] += 1

        def on_wrench(msg):
            f = msg.wrench.force
            forces.append((time.monotonic(), float(np.linalg.norm([f.x, f.y, f.z]))))
        pub = node.create_publisher(JointState, '/exo/joint_states', 10)
        node.create_subscription(JointState, '/teleop/feedback_torque', on_torque, 10)
        node.create_subscription(WrenchStamped, '/teleop/follower/wrench', on_wrench, 10)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        stop = threading.Event()
        spinner = threading.Thread(target=lambda: [executor.spin_once(0.01)
                                                   for _ in iter(stop.is_set, True)])
        realtime = LoopPriority()  # this thread, and so the spinner, and the DDS threads
        spinner.start()
        try:
            dt = 1.0 / RATE_HZ
            t_start = None
            start_deadline = time.monotonic() + 60.0
            while not forces and time.monotonic() < start_deadline:  # the link carries
                pub.publish(joint_state(node.get_clock().now().to_msg(), plant.q, plant.qd,
                                        [0.0] * 4))
                time.sleep(dt)
            time.sleep(1.0)
            forces.clear()
            t_start = time.monotonic()
            next_s = t_start
            host_stalls = 0
            pushing_until = t_start + push_s
            end = pushing_until + 2.0
            contact_s = end - t_start  # what the follower's wrenches are counted over
            while time.monotonic() < end:
                st = plant.state
                J = st.frame_jacobian('hand')[:3]
                p = st.frame_pose('hand')[:3, 3]
                v = J @ plant.qd
                target = p0 + push_m * direction
                now = time.monotonic()
                f_h = k_h * (target - p) - b_h * v if now < pushing_until else np.zeros(3)
                pub.publish(joint_state(node.get_clock().now().to_msg(), plant.q, plant.qd,
                                        [0.0] * 4))
                plant.step(st.g + feedback['tau'] + J.T @ f_h, dt)
                plant.sense()
                next_s += dt
                late_s = time.monotonic() - next_s
                if late_s > CATCH_UP_S:  # the host stalled this process: the plant stalls
                    next_s += late_s     # with it, not steps the lost time with old feedback
                    host_stalls += 1
                time.sleep(max(0.0, next_s - time.monotonic()))
        finally:
            stop.set()
            spinner.join()
            realtime.undo()
            node.destroy_node()
            for proc in reversed(procs):
                proc.terminate()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
    f = np.array([x for _, x in forces]) if forces else np.zeros(1)
    touching = f[f > TOUCH_N] if (f > TOUCH_N).any() else np.zeros(1)
    return {'force_max_n': float(f.max()), 'force_p95_n': float(np.percentile(touching, 95)),
            'samples': len(forces), 'touching': int((f > TOUCH_N).sum()),
            'host_stalls': host_stalls, 'wrench_hz': len(forces) / contact_s,
            'feedback_msgs': feedback['n']}
