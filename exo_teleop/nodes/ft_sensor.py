"""`ft_sensor`: ATI Net F/T (RDT over UDP) -> /exo/ft/<name> (WrenchStamped, stamped at receipt).

One RDT client per sensor (a receive thread each): start request, records decoded and
converted with the sensor's counts per force/torque, out-of-order records dropped, lost ones
counted, malformed packets counted and ignored. Each wake-up publishes the newest record
queued (the others counted as superseded): a reader that fell behind its 1 kHz stream never
publishes a backlog of old records stamped now. `~/bias` tares every sensor in software (also
at start when bias_on_start). Status bits, saturation and stale data (no record for
stale_timeout_s) go to /diagnostics. Optional first-order low-pass (lowpass_hz > 0).
The wrench is the one the arm applies on the exoskeleton, in the sensor frame (frame_id).
"""

import math
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from std_srvs.srv import Trigger

from ..core.safety import ON_SCHEDULE_FRACTION, OnScheduleAge
from ..devices import rdt
from ..devices.datagram import TRANSPORTS, open_endpoint
from ..devices.errors import MalformedFrameError
from .broadcast import diagnostics_qos
from .common import ParameterError, accept, declare, reject, run_node
from .intra import TopicNode, active_hub

RETRY_START_S = 0.5  # resend the start request while nothing arrives
READER_IDLE_S = 1.0  # the reader (thread or loop stage) has not looked for this long


class RdtClient:
    """One sensor's RDT stream; each accepted record goes to `on_record(values, status)`.

    Alone, `start_thread()` receives in a thread of its own (every record published unless a
    newer one is already queued). In the real-time loop, `drain(now_s)` is called once a
    cycle: it reads what is queued and passes on only the newest record. `clock()` [s] is the
    node's clock (staleness, start retries).
    """

    def __init__(self, name: str, endpoint, target: tuple, cpf: float, cpt: float,
                 on_record, clock=time.monotonic, stale_timeout_s: float = 0.01):
        self.name = name
        self.endpoint = endpoint
        self.target = target
        self.cpf, self.cpt = cpf, cpt
        self.on_record = on_record
        self.clock = clock
        self.received = 0
        self.lost = 0
        self.out_of_order = 0
        self.malformed = 0
        self.superseded = 0  # valid records not published: a newer one was already queued
        self.last_status = 0
        self.last_receipt = 0.0  # clock() of the newest record, 0 = none yet
        # the newest record's age in the reader's on-schedule time (core.safety.OnScheduleAge):
        # a reader stalled by its host has not lost the sensor
        self.age = OnScheduleAge(ON_SCHEDULE_FRACTION * stale_timeout_s)
        self._last_start = -math.inf
        self._sequence = None
        self._stop = threading.Event()
        self._thread = None

    def start_thread(self) -> None:
        self._thread = threading.Thread(target=self._run, name=f'rdt-{self.name}', daemon=True)
        self._thread.start()

    def _request_start(self, now: float) -> None:
        """(Re)send the start request while no record came for RETRY_START_S."""
        if now - max(self.last_receipt, self._last_start) > RETRY_START_S:
            try:
                self.endpoint.sendto(rdt.encode_request(rdt.CMD_START_REALTIME, 0),
                                     self.target)
            except OSError:
                pass
            self._last_start = now

    def _run(self) -> None:
        while not self._stop.is_set():
            self._request_start(self.clock())
            try:  # wakes at least every max_step_s: a silent sensor is judged in time
                packet = self.endpoint.recv(min(0.05, self.age.max_step_s))
            except OSError:
                continue
            newest = self._accept(packet[0]) if packet is not None else None
            self._deliver_newest(newest)

    def drain(self, now_s: float) -> None:
        """Loop stage: read every queued packet, deliver the newest valid record."""
        self._request_start(now_s)
        self._deliver_newest(None)

    def _deliver_newest(self, newest) -> None:
        """Read what else is queued now and deliver only the newest valid record: a reader
        that fell behind (a stalled host) skips to the present instead of publishing ever
        older records stamped now (counted as superseded, never silently)."""
        while True:
            try:
                packet = self.endpoint.recv(0.0)
            except OSError:
                break
            if packet is None:
                break
            record = self._accept(packet[0])
            if record is not None:
                self.superseded += newest is not None
                newest = record
        self.age.check(self.clock())
        if newest is not None:
            self._deliver(newest)

    def _accept(self, data: bytes):
        """The decoded record, or None (malformed or out of order: counted)."""
        try:
            record = rdt.decode_record(data)
        except MalformedFrameError:
            self.malformed += 1
            return None
        gap = rdt.sequence_gap(self._sequence, record.rdt_sequence)
        if gap < 0:
            self.out_of_order += 1
            return None
        self._sequence = record.rdt_sequence
        self.lost += gap
        self.received += 1
        self.last_status = record.status
        self.last_receipt = self.clock()
        self.age.heard(self.last_receipt)
        return record

    def _deliver(self, record) -> None:
        try:
            self.on_record(record.wrench(self.cpf, self.cpt), record.status)
        except Exception:  # noqa: BLE001 - the ROS context went away under us (shutdown)
            if rclpy.ok():
                raise
            self._stop.set()

    def close(self) -> None:
        """Send stop, end the thread, close the endpoint."""
        self._stop.set()
        try:
            self.endpoint.sendto(rdt.encode_request(rdt.CMD_STOP, 0), self.target)
        except OSError:
            pass
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self.endpoint.close()


class FtSensor(TopicNode):
    """The F/T sensor node (see module docstring)."""

    NAME = 'ft_sensor'
    EXECUTOR = 'single'  # device threads: the stock executor (docs/node-graph.md, "Executors")

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        names = declare(self, 'sensors', ['elbow', 'hand'], 'sensor names', read_only=True)
        if not names or len(set(names)) != len(names):
            raise ParameterError(f'sensors: need distinct names, got {list(names)}')
        self.bias_on_start = declare(self, 'bias_on_start', False,
                                     'tare every sensor from its first records')
        self.stale_timeout_s = declare(self, 'stale_timeout_s', 0.01,
                                       'no record for this long -> stale [s]', min_value=1e-4)
        self.transport = declare(self, 'transport', 'udp',
                                 f'RDT transport: {" | ".join(TRANSPORTS)} (inprocess: lockstep)',
                                 read_only=True)
        if self.transport not in TRANSPORTS:
            raise ParameterError(f'transport: must be one of {TRANSPORTS}, got '
                                 f'{self.transport!r}')
        self.lowpass_hz = declare(self, 'lowpass_hz', 0.0,
                                  'first-order low-pass cut-off, 0 = off [Hz]', min_value=0.0)
        self.sensors = {}
        for i, name in enumerate(names):
            cfg = {
                'address': declare(self, f'{name}.address', '127.0.0.1', 'sensor IP',
                                   read_only=True),
                'port': declare(self, f'{name}.port', rdt.RDT_PORT + i, 'RDT UDP port',
                                read_only=True, min_value=1, max_value=65535),
                'frame_id': declare(self, f'{name}.frame_id', f'{name}_ft', 'sensor frame',
                                    read_only=True),
                'counts_per_force': declare(self, f'{name}.counts_per_force', 1e6,
                                            'counts per N', read_only=True),
                'counts_per_torque': declare(self, f'{name}.counts_per_torque', 1e6,
                                             'counts per N m', read_only=True),
            }
            for key in ('counts_per_force', 'counts_per_torque'):
                if not (math.isfinite(cfg[key]) and cfg[key] > 0):
                    raise ParameterError(f'{name}.{key}: must be > 0, got {cfg[key]}')
            self.sensors[name] = cfg
        if not self.stale_timeout_s > 0:
            raise ParameterError(f'stale_timeout_s: must be > 0, got {self.stale_timeout_s}')
        if not self.lowpass_hz >= 0:
            raise ParameterError(f'lowpass_hz: must be >= 0, got {self.lowpass_hz}')
        self._lock = threading.Lock()
        self.bias = {name: [0.0] * 6 for name in self.sensors}
        self.filtered = {name: None for name in self.sensors}
        self._bias_pending = set(self.sensors) if self.bias_on_start else set()
        self.pubs = {name: self.create_publisher(WrenchStamped, f'/exo/ft/{name}', 10)
                     for name in self.sensors}
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', diagnostics_qos())
        self.create_service(Trigger, '~/bias', self._on_bias)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.rdt_clients = {
            name: RdtClient(name, open_endpoint(self.transport), (cfg['address'], cfg['port']),
                            cfg['counts_per_force'], cfg['counts_per_torque'],
                            self._receiver(name), clock=self.now_s,
                            stale_timeout_s=self.stale_timeout_s)
            for name, cfg in self.sensors.items()}
        hub = active_hub()
        if hub is not None and hub.loop is not None:  # the loop thread reads the sockets
            hub.loop.add_stage('read', self.read_stage, order=10)
        else:
            for client in self.rdt_clients.values():
                client.start_thread()
        self.create_timer(0.5, self._publish_diagnostics)
        self.get_logger().info('sensors ' + ', '.join(
            f'{n} {c["address"]}:{c["port"]} ({c["frame_id"]})' for n, c in self.sensors.items()))


    def read_stage(self, t_s: float, period_s: float) -> None:
        """Loop stage: the newest wrench of each sensor (before the driver's joint state)."""
        for client in self.rdt_clients.values():
            client.drain(t_s)

    def _on_parameters(self, params):
        for param in params:
            if param.name == 'stale_timeout_s' and not param.value > 0:
                return reject('stale_timeout_s: must be > 0')
            if param.name == 'lowpass_hz' and not param.value >= 0:
                return reject('lowpass_hz: must be >= 0')
        for param in params:
            if param.name in ('stale_timeout_s', 'lowpass_hz', 'bias_on_start'):
                setattr(self, param.name, param.value)
            if param.name == 'stale_timeout_s':
                for client in self.rdt_clients.values():
                    client.age.max_step_s = ON_SCHEDULE_FRACTION * param.value
        return accept()

    def _receiver(self, name: str):
        publisher, frame_id = self.pubs[name], self.sensors[name]['frame_id']

        def on_record(values, status) -> None:
            stamp = self.stamp_now()  # receipt time
            with self._lock:
                if name in self._bias_pending:
                    self.bias[name] = list(values)
                    self._bias_pending.discard(name)
                out = [v - b for v, b in zip(values, self.bias[name], strict=True)]
                out = self._lowpass(name, out)
            msg = WrenchStamped()
            msg.header.stamp = stamp
            msg.header.frame_id = frame_id
            f, t = msg.wrench.force, msg.wrench.torque
            f.x, f.y, f.z, t.x, t.y, t.z = out
            publisher.publish(msg)
        return on_record

    def _lowpass(self, name: str, values: list[float]) -> list[float]:
        if self.lowpass_hz <= 0.0:
            return values
        previous = self.filtered[name]
        rate_hz = 1000.0
        alpha = 1.0 - math.exp(-2.0 * math.pi * self.lowpass_hz / rate_hz)
        out = values if previous is None else [p + alpha * (v - p)
                                               for p, v in zip(previous, values, strict=True)]
        self.filtered[name] = out
        return out

    def _on_bias(self, request, response):
        with self._lock:
            self._bias_pending = set(self.sensors)
        response.success = True
        response.message = 'bias taken from the next record of each sensor'
        return response

    def close(self) -> None:
        """Stop every client."""
        for client in self.rdt_clients.values():
            client.close()

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        now = self.now_s()
        for name, client in self.rdt_clients.items():
            status = DiagnosticStatus(name=f'ft_sensor: {name}',
                                      hardware_id=f'{client.target[0]}:{client.target[1]}')
            age = client.age.age_s  # as the reader judged it (on-schedule time)
            idle_s = now - client.age.last_event_s
            if client.last_status & rdt.STATUS_SATURATION:
                status.level, status.message = DiagnosticStatus.ERROR, 'saturation'
            elif client.last_status & rdt.STATUS_ERROR:
                status.level, status.message = DiagnosticStatus.ERROR, 'sensor error status'
            elif age > self.stale_timeout_s:
                status.level, status.message = DiagnosticStatus.ERROR, 'stale: no data'
            elif idle_s > READER_IDLE_S:
                status.level, status.message = DiagnosticStatus.ERROR, 'stale: reader not running'
            else:
                status.level, status.message = DiagnosticStatus.OK, 'streaming'
            status.values = [KeyValue(key=k, value=str(v)) for k, v in (
                ('received', client.received), ('lost', client.lost),
                ('out_of_order', client.out_of_order), ('malformed', client.malformed),
                ('superseded', client.superseded),
                ('status', f'{client.last_status:#010x}'), ('age_s', f'{age:.4f}'))]
            array.status.append(status)
        self.diag_pub.publish(array)


def main(args=None):
    """ros2 run exo_teleop ft_sensor."""
    return run_node(FtSensor, args)


if __name__ == '__main__':
    raise SystemExit(main())
