"""`mock_hardware`: the core plant behind emulated devices, so the drivers run unchanged.

- MIT-mode motors on a python-can `virtual` channel (drivers composed in this process) or a
  socketcand-protocol server on 127.0.0.1:socketcand_port (drivers in other processes).
- ATI RDT sensors on 127.0.0.1 UDP ports, the cuff forces in each sensor's frame.
- The human arm follows `scenario` (idle, sinusoid, circle, random_smooth).
- Ground truth on /mock/truth/* (exo joint states, arm joint states, friction, external
  torque, cuff wrenches in exo_base), at truth_rate_hz.
- Fault injection by parameter, at run time: fault_silent_motor, fault_error_motor +
  fault_error_code, fault_sensor_stall, fault_sensor_saturate, fault_garbage.
- On /diagnostics ('mock_hardware: plant', wall clock, for fault campaigns): when a fault
  parameter last changed (`fault_changed_at_s`), and the plant steps at which the applied
  torque last went to zero on every joint or away from it (`torque_off_at_s`,
  `torque_on_at_s`: the newest 16 each; zero = |tau| < 0.02 N m).

Real time (default): the plant runs in a thread of its own at rate_hz, like hardware; the
same thread sends the RDT records (each sensor at its rate, ft_rate_hz or sensor_rate_hz: the
force of the step just taken). The truth
has a thread of its own too, not an executor timer: each wake of rclpy's executor costs more
than the six messages it would publish (measured: 27-29 % of a core at 100 Hz on the
executor, 10-11 % in a thread; the executor then serves parameters, services and
diagnostics only).
Lockstep (`lockstep: true`, composed under the real-time loop): no threads; each loop cycle
first answers the command frames that arrived (virtual CAN: each reply is the state at the
start of the cycle, as a motor answers at once), sends one RDT record per sensor
(`rdt_transport: inprocess`), publishes the truth every 1/truth_rate_hz, then steps the plant
over the loop period with the torques just commanded: the same one cycle of delay as on the
bus, and the same messages for the same seed.
"""

import collections
import threading
import time
from types import SimpleNamespace

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from ..bag import cdr
from ..core.friction import FrictionParams
from ..core.human import CuffTrack, HumanArm, HumanArmParams, random_smooth_motion
from ..core.plant import Plant, PlantParams
from ..core.tables import JOINT_NAMES, N_JOINTS
from ..core.tables import SENSOR_FRAME_OF as SENSOR_FRAMES
from ..core.trajectory import CircleParams, JointReference
from ..devices import mit
from ..devices.motors import MotorConfig
from ..mock.can_servers import SocketcandServer, VirtualCanServer
from ..mock.mit_firmware import MotorBank
from ..mock.rdt_sensor import RdtSensorServer
from ..mock.timing import GapMeter
from ..realtime import try_promote_thread
from .broadcast import diagnostics_qos
from .common import (
    ParameterError,
    accept,
    diag_status,
    publish_diagnostics,
    reject,
    run_node,
)
from .intra import TopicNode, active_hub
from .mock_params import check_mock_parameters, declare_mock_parameters, sensor_rates, wired

MAX_CATCH_UP_STEPS = 50  # after a stall longer than 50 steps, plant time is dropped
ZERO_TORQUE_NM = 0.02  # |tau| below this on every joint counts as zero (MIT quantum 0.016)
TORQUE_EDGES_KEPT = 16  # the newest torque on/off edges, on /diagnostics


class MockHardware(TopicNode):
    """Plant + emulated motors and sensors (see module docstring)."""

    NAME = 'mock_hardware'
    EXECUTOR = 'single'  # device threads: the stock executor (docs/node-graph.md, "Executors")

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        p = self.p = declare_mock_parameters(self)
        check_mock_parameters(p)
        self.plant = Plant(PlantParams(q0_rad=tuple(p['q0_rad']),
                                       friction=FrictionParams().scaled(p['friction_scale'])))
        self.dt = 1.0 / p['rate_hz']
        self.arm = self._make_arm(p['scenario'], p['seed'])
        self.cuffs = CuffTrack(self.arm)  # the arm at each plant step, from 10 ms samples
        self.detached = p['scenario'] == 'detached'  # no arm in the cuffs (tracking study)
        motor_ids, directions = wired(p)  # as mounted (a rig built wrong: swapped, inverted)
        configs = [MotorConfig(joint=j, motor_id=m, channel=p['can_channel'],
                               direction=d, zero_offset_rad=z, transmission_ratio=r)
                   for j, m, d, z, r in zip(JOINT_NAMES, motor_ids, directions,
                                            p['zero_offset_rad'], p['transmission_ratio'],
                                            strict=True)]
        self.motor_ids = [c.motor_id for c in configs]
        self.t_sim = 0.0  # [s] plant time: the emulated firmware's clock too
        self.bank = MotorBank(configs, clock=lambda: self.t_sim,
                              can_timeout_s=p['motor_can_timeout_s'])
        self.bank.set_joint_states(self.motor_ids, self.plant.q, self.plant.qd)
        hub = active_hub()
        self.lockstep = p['lockstep']
        # the emulated devices model hardware, which the host's load does not preempt:
        # their threads (plant, CAN replies) run SCHED_FIFO when allowed (lockstep: unused)
        self.thread_priority = 0 if self.lockstep else p['thread_priority']
        self.scheduling_errors = []
        if self.lockstep and (hub is None or hub.loop is None):
            raise ParameterError('lockstep: needs the real-time loop (compose --lockstep)')
        if self.lockstep and p['can_interface'] != 'virtual':
            raise ParameterError('lockstep: needs can_interface virtual')
        try:
            if p['can_interface'] == 'virtual':
                self.can = VirtualCanServer(self.bank, p['can_channel'],
                                            threaded=not self.lockstep,
                                            thread_priority=self.thread_priority)
            else:
                self.can = SocketcandServer(self.bank, p['can_channel'], p['socketcand_port'],
                                            thread_priority=self.thread_priority)
        except OSError as err:
            raise ParameterError(f'socketcand_port: cannot listen on 127.0.0.1:'
                                 f'{p["socketcand_port"]} ({err})') from err
        self._wrench_lock = threading.Lock()
        self._sensor_wrench = {name: (0.0,) * 6 for name in p['sensors']}
        self.sensors = {}
        rates = sensor_rates(p)
        for name in p['sensors']:
            if name == p['missing_sensor']:
                continue  # miswired: nothing answers on its port
            self.sensors[name] = RdtSensorServer(
                name, p[f'{name}.port'], self._wrench_source(name), rates[name],
                p['counts_per_force'], p['counts_per_torque'], transport=p['rdt_transport'],
                threaded=False)  # stepped by the plant (thread or loop): one GIL owner less
        self.steps = 0
        self.fault_changed_at_s = 0.0  # wall clock of the last fault_* change (0: none)
        self.dropped_steps = 0
        self.plant_gaps = GapMeter()  # the longest real time between two plant steps
        self.applied_torque = np.zeros(N_JOINTS)
        # wall clock of each plant step at which the applied torque went to zero on every
        # joint ('off') or away from it ('on'): a campaign times its faults by the plant's own
        # steps (1 ms), not by truth samples that a loaded host delivers late
        self.torque_on = False
        self.torque_edges = {'on': collections.deque(maxlen=TORQUE_EDGES_KEPT),
                             'off': collections.deque(maxlen=TORQUE_EDGES_KEPT)}
        # the same edges in plant time [s] (the emulated firmware's clock: its CAN timeout;
        # after a stall the plant catches up faster than the wall clock)
        self.torque_edges_plant = {'on': collections.deque(maxlen=TORQUE_EDGES_KEPT),
                                   'off': collections.deque(maxlen=TORQUE_EDGES_KEPT)}
        self._plant_lock = threading.Lock()
        self._stop = threading.Event()
        self._truth = {name: self.create_publisher(JointState, f'/mock/truth/{name}', 10)
                       for name in ('joint_states', 'arm_joint_states', 'friction',
                                    'external_torque')}
        self._truth_wrench = {name: self.create_publisher(
            WrenchStamped, f'/mock/truth/wrench/{name}', 10) for name in p['sensors']}
        self.add_on_set_parameters_callback(self._on_parameters)
        self._apply_faults(p)
        self._threads = []
        if self.lockstep:
            self._truth_every = max(1, round(p['rate_hz'] / p['truth_rate_hz']))
            hub.loop.add_stage('step', self.step_stage, order=0)
        else:
            self._threads = [threading.Thread(target=target, name=name, daemon=True)
                             for target, name in ((self._run_plant, 'mock-plant'),
                                                  (self._run_truth, 'mock-truth'))]
            for thread in self._threads:
                thread.start()
        self._scheduling_timer = self.create_timer(2.0, self._report_scheduling)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', diagnostics_qos())
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f'plant at {p["rate_hz"]:g} Hz, scenario {p["scenario"]}, motors {self.motor_ids} '
            f'on {p["can_interface"]} {p["can_channel"]}'
            + (f' (socketcand 127.0.0.1:{self.can.port})' if p['can_interface'] != 'virtual'
               else '')
            + ', sensors ' + ', '.join(f'{n} udp 127.0.0.1:{s.port}'
                                       for n, s in self.sensors.items()))

    def _make_arm(self, scenario: str, seed: int) -> HumanArm:
        exo = self.plant.exo
        params = HumanArmParams()
        if scenario == 'sinusoid':
            return HumanArm(exo, params)
        if scenario == 'random_smooth':
            return HumanArm(exo, params, random_smooth_motion(params, seed))
        if scenario == 'circle':
            ref = JointReference.circle(exo, CircleParams(), self.dt)
            return HumanArm(exo, params, lambda t: ref.q_ref[[ref.index(int(round(x / self.dt)))
                                                                for x in t]])
        centre = np.asarray(params.centre_rad, dtype=float)
        return HumanArm(exo, params, lambda t: np.tile(centre, (len(t), 1)))

    def _wrench_source(self, name: str):
        def source() -> tuple:
            with self._wrench_lock:
                return self._sensor_wrench[name]
        return source

    def close(self) -> None:
        """Stop the plant and the emulated devices."""
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=1.0)
        self.can.close()
        for sensor in self.sensors.values():
            sensor.close()

    # -- faults -------------------------------------------------------------------------
    def _on_parameters(self, params):
        changes = {p.name: p.value for p in params}
        for name in ('fault_silent_motor', 'fault_error_motor'):
            if name in changes and changes[name] not in (0, *self.motor_ids):
                return reject(f'{name}: must be 0 or one of {self.motor_ids}')
        for name in ('fault_sensor_stall', 'fault_sensor_saturate'):
            if name in changes and changes[name] not in ('', *self.sensors):
                return reject(f'{name}: must be empty or one of {list(self.sensors)}')
        self.p = dict(self.p, **changes)
        self._apply_faults(self.p)
        if any(name.startswith('fault_') for name in changes):
            # when the emulated devices changed (wall clock, as the truth's stamps): a fault
            # campaign times its reactions from here, not from its own request
            self.fault_changed_at_s = time.time()
        return accept()

    def _apply_faults(self, p: dict) -> None:
        with self.bank.lock:
            for motor_id, motor in self.bank.motors.items():
                motor.silent = motor_id == p['fault_silent_motor']
                motor.error = p['fault_error_code'] if motor_id == p['fault_error_motor'] else 0
        for name, sensor in self.sensors.items():
            sensor.stall = p['fault_sensor_stall'] == name
            sensor.saturate = p['fault_sensor_saturate'] == name
            sensor.garbage = p['fault_garbage']
        self._garbage_next = 0.0

    def _send_garbage(self) -> None:
        """A wrong-DLC reply and a reply from an unknown motor id."""
        self.can.send(0x000, bytes([self.motor_ids[0], 1, 2]))
        self.can.send(0x000, mit.encode_reply(0x7E, 0.0, 0.0, 0.0, 30, 0, mit.MotorRanges()))

    # -- the plant ------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        """The emulated devices' own timing (real time; the benchmarks read it)."""
        errors = self.scheduling_errors + self.can.scheduling_errors
        values = {'steps': self.steps, 'dropped_steps': self.dropped_steps,
                  'plant_max_gap_ms': f'{self.plant_gaps.max_s * 1e3:.2f}',
                  'plant_window_max_gap_ms': f'{self.plant_gaps.take_window() * 1e3:.2f}',
                  # the longest time the emulated motors gave no reply (real time): a motor
                  # 'silent' this long was silent, the host starved the emulation
                  'can_reply_max_gap_ms': f'{self.can.reply_gaps.max_s * 1e3:.2f}',
                  'can_reply_window_max_gap_ms':
                      f'{self.can.reply_gaps.take_window() * 1e3:.2f}',
                  'fault_changed_at_s': f'{self.fault_changed_at_s:.6f}',
                  'torque_on': str(self.torque_on).lower(),
                  **{f'torque_{kind}_at_s': ' '.join(f'{t:.6f}' for t in list(edges))
                     for kind, edges in self.torque_edges.items()},
                  'scheduling': 'normal' if errors or not self.thread_priority
                  else f'SCHED_FIFO {self.thread_priority}'}
        publish_diagnostics(self, self.diag_pub, diag_status(
            'mock_hardware: plant', DiagnosticStatus.OK, 'emulating', values))

    def before_spin(self) -> None:
        """Alone in its process (run_node): the executor thread too runs SCHED_FIFO, one below
        the device threads. They share its GIL: at normal priority a CPU hog could preempt it
        while it holds the GIL and so stall the devices anyway (priority inversion; measured:
        plant gaps of 45-90 ms beside two busy processes)."""
        if self.thread_priority > 1:
            try_promote_thread(self.thread_priority - 1, self.scheduling_errors)

    def _report_scheduling(self) -> None:
        """Once, a WARN if the device threads could not get their real-time priority."""
        self._scheduling_timer.cancel()
        errors = sorted(set(self.scheduling_errors + self.can.scheduling_errors))
        if errors:
            self.get_logger().warn('emulated devices at normal scheduling (a CPU hog can make '
                                   f'them late like a failing motor): {errors[0]}')

    def _run_plant(self) -> None:
        """Real-time plant loop in its own thread (like hardware: independent of the executor).

        Sleeps to each 1/rate_hz deadline; after a stall it catches up at most
        MAX_CATCH_UP_STEPS steps and drops the rest (plant time then lags wall time).
        """
        try_promote_thread(self.thread_priority, self.scheduling_errors)
        next_deadline = time.monotonic()
        while not self._stop.is_set():
            self.plant_gaps.note()
            self._step_plant()
            self._send_records(time.monotonic())
            next_deadline += self.dt
            now = time.monotonic()
            if now - next_deadline > MAX_CATCH_UP_STEPS * self.dt:
                self.dropped_steps += int((now - next_deadline) / self.dt)
                next_deadline = now
            delay = next_deadline - now
            if delay > 0:
                time.sleep(delay)

    def _run_truth(self) -> None:
        """Truth publisher thread: every 1/truth_rate_hz, one below the device threads (it
        holds their GIL while it publishes, like the executor); a late wake publishes once
        and skips the periods it missed."""
        if self.thread_priority > 1:
            try_promote_thread(self.thread_priority - 1, self.scheduling_errors)
        period_s = 1.0 / self.p['truth_rate_hz']
        next_deadline = time.monotonic()
        while not self._stop.wait(max(0.0, next_deadline - time.monotonic())):
            try:
                self._publish_truth()
            except Exception:  # noqa: BLE001 - the context shut down (Ctrl-C) beneath it
                if self.context.ok():
                    raise
                return
            next_deadline = max(next_deadline + period_s, time.monotonic())

    def step_stage(self, t_s: float, period_s: float) -> None:
        """Lockstep loop stage (see the module docstring)."""
        self.can.poll()
        self._send_records(t_s)
        substeps = max(1, round(period_s / self.dt))
        for _ in range(substeps):
            if self.steps % self._truth_every == 0:
                self._publish_truth()
            self._step_plant()

    def _send_records(self, now_s: float) -> None:
        """Each sensor answers its requests and sends a record when one is due (its rate)."""
        for sensor in self.sensors.values():
            sensor.step(now_s)

    def _step_plant(self) -> None:
        plant = self.plant
        pos, vel = (None, None) if self.detached else self.cuffs.at(self.t_sim)
        with self._plant_lock:
            plant.sense(pos, vel)
            tau = np.array(self.bank.joint_torques(self.motor_ids))
            self.applied_torque = tau
            self._note_torque_edge(tau)
            plant.step(tau, self.dt)
            self.t_sim += self.dt
            self.steps += 1
            self.bank.set_joint_states(self.motor_ids, plant.q, plant.qd)
            self._update_sensor_wrenches()
        if self.p['fault_garbage'] and self.t_sim >= self._garbage_next:
            self._garbage_next = self.t_sim + 0.1
            self._send_garbage()

    def _note_torque_edge(self, tau: np.ndarray) -> None:
        on = max(map(abs, tau.tolist())) >= ZERO_TORQUE_NM  # floats: 6x cheaper than numpy
        if on != self.torque_on:
            self.torque_on = on
            self.torque_edges['on' if on else 'off'].append(time.time())
            self.torque_edges_plant['on' if on else 'off'].append(self.t_sim)

    def _update_sensor_wrenches(self) -> None:
        data, exo = self.plant.state.data, self.plant.exo
        forces = {'elbow': self.plant.f_elbow, 'hand': self.plant.f_hand}
        wrenches = {}
        for name in self.sensors:
            R = data.oMf[exo.frame_ids[SENSOR_FRAMES[name]]].rotation
            wrenches[name] = (*(R.T @ forces[name]).tolist(), 0.0, 0.0, 0.0)
        with self._wrench_lock:
            self._sensor_wrench.update(wrenches)

    def _publish_truth(self) -> None:
        stamp = self.stamp_now()
        with self._plant_lock:
            self._publish_truth_locked(stamp)

    def _publish_truth_locked(self, stamp) -> None:
        """The truth as CDR bytes (bag/cdr.py's encoders on plain records, the same bytes as
        rclpy's): a third of the cost of building and publishing six messages 100 times a
        second, on the emulator's GIL."""
        plant, header = self.plant, SimpleNamespace(stamp=stamp, frame_id='')

        def states(position=(), velocity=(), effort=()) -> bytes:
            return cdr.joint_state(SimpleNamespace(
                header=header, name=JOINT_NAMES, position=list(position),
                velocity=list(velocity), effort=list(effort)))
        self._truth['joint_states'].publish(states(plant.q.tolist(), plant.qd.tolist(),
                                                   self.applied_torque.tolist()))
        arm_q = self.arm.joint_positions(np.array([self.t_sim]))[0]
        self._truth['arm_joint_states'].publish(states(arm_q.tolist()))
        self._truth['friction'].publish(states(effort=plant.tau_f.tolist()))
        self._truth['external_torque'].publish(states(effort=plant.tau_ext.tolist()))
        forces = {'elbow': plant.f_elbow, 'hand': plant.f_hand}
        base = SimpleNamespace(stamp=stamp, frame_id='exo_base')
        for name, pub in self._truth_wrench.items():
            fx, fy, fz = forces[name].tolist()
            pub.publish(cdr.wrench_stamped(SimpleNamespace(header=base, wrench=SimpleNamespace(
                force=SimpleNamespace(x=fx, y=fy, z=fz),
                torque=SimpleNamespace(x=0.0, y=0.0, z=0.0)))))


def main(args=None):
    """ros2 run exo_teleop mock_hardware."""
    return run_node(MockHardware, args)


if __name__ == '__main__':
    raise SystemExit(main())
