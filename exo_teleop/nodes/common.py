"""Shared node helpers: parameter declaration with descriptors, JointState conversion, main()."""

import math
import os
import signal
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidHandle,
    InvalidParameterTypeException,
    InvalidParameterValueException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState

from ..core.tables import JOINT_NAMES
from .dds_scope import start_host_local  # noqa: F401 - the nodes' and tools' one name
from .futures import wait_for


class ParameterError(ValueError):
    """A node parameter is invalid at start-up (the message names it)."""


def declare(node, name: str, default, description: str, *, read_only: bool = False,
            min_value=None, max_value=None):
    """Declare a parameter with a description (and range for scalars); return its value."""
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if isinstance(default, float) and (min_value is not None or max_value is not None):
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(-1e300 if min_value is None else min_value),
            to_value=float(1e300 if max_value is None else max_value), step=0.0)]
    elif isinstance(default, int) and not isinstance(default, bool) and (
            min_value is not None or max_value is not None):
        descriptor.integer_range = [IntegerRange(
            from_value=int(-2 ** 62 if min_value is None else min_value),
            to_value=int(2 ** 62 if max_value is None else max_value), step=1)]
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except (InvalidParameterValueException, InvalidParameterTypeException) as err:
        raise ParameterError(f'{name}: {err}') from err
    # the code's default, whatever an override set (tools/interfaces.py documents it)
    node.__dict__.setdefault('declared_defaults', {})[name] = default
    return value


def reject(reason: str) -> SetParametersResult:
    """A failed parameter-change result with its reason."""
    return SetParametersResult(successful=False, reason=reason)


def accept() -> SetParametersResult:
    """A successful parameter-change result."""
    return SetParametersResult(successful=True)


def joint_vector(msg, field: str, joints=JOINT_NAMES) -> list[float]:
    """Values of `field` of a JointState in chain order, reordered by name.

    Raises ValueError naming the problem: a missing joint, a short array, a non-finite value.
    """
    values = getattr(msg, field)
    if len(values) != len(msg.name):
        raise ValueError(f'{field}: {len(values)} values for {len(msg.name)} names')
    if tuple(msg.name) == tuple(joints):  # the usual case: already in chain order
        out = [float(v) for v in values]
        if all(map(math.isfinite, out)):
            return out
    index = {name: i for i, name in enumerate(msg.name)}
    out = []
    for joint in joints:
        if joint not in index:
            raise ValueError(f'joint {joint!r} missing (names: {list(msg.name)})')
        value = float(values[index[joint]])
        if not math.isfinite(value):
            raise ValueError(f'{field} of {joint!r} is not finite ({value})')
        out.append(value)
    return out


def joint_state(stamp, position=None, velocity=None, effort=None,
                joints=JOINT_NAMES) -> JointState:
    """A JointState with all joints in chain order; None fields stay empty."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(joints)
    msg.position = _floats(position)
    msg.velocity = _floats(velocity)
    msg.effort = _floats(effort)
    return msg


def _floats(values) -> list[float]:
    """values as a list of Python floats ([] for None); an array in one call (a few times
    per message, several messages per 1 kHz cycle)."""
    if values is None:
        return []
    if isinstance(values, np.ndarray):
        return values.astype(float, copy=False).tolist()
    return [float(x) for x in values]


def read_joint_state(node, msg, topic: str, *fields: str, optional: tuple = ()):
    """The `fields` of a JointState as arrays in chain order, or None after a throttled WARN
    naming `topic` (the caller counts the rejection). A field in `optional` may be empty
    (then zeros)."""
    try:
        return tuple(np.zeros(len(JOINT_NAMES)) if f in optional and not len(getattr(msg, f))
                     else np.array(joint_vector(msg, f)) for f in fields)
    except ValueError as err:
        node.get_logger().warn(f'{topic} rejected: {err}', throttle_duration_sec=1.0)
        return None


def publish_diagnostics(node, publisher, *statuses: DiagnosticStatus) -> None:
    """One DiagnosticArray stamped now."""
    array = DiagnosticArray(status=list(statuses))
    array.header.stamp = node.get_clock().now().to_msg()
    publisher.publish(array)


def stamp_s(msg) -> float:
    """header.stamp in seconds."""
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def diag_status(name: str, level: int, message: str, values: dict) -> DiagnosticStatus:
    """A DiagnosticStatus with key/values (floats to 4 significant digits)."""
    return DiagnosticStatus(
        name=name, hardware_id=name.split(':')[0], level=level, message=message,
        values=[KeyValue(key=k, value=f'{v:.4g}' if isinstance(v, float) else str(v))
                for k, v in values.items()])


def float_list(node, name: str, default: list, description: str, length: int = 4,
               min_value: float | None = None, strict: bool = False,
               read_only: bool = False) -> list[float]:
    """Declare a float array of `length` values; ParameterError naming it when not."""
    value = list(declare(node, name, [float(x) for x in default], description,
                         read_only=read_only))
    check_float_list(name, value, length, min_value, strict)
    return value


def check_float_list(name: str, value, length: int = 4, min_value: float | None = None,
                     strict: bool = False) -> None:
    """ParameterError naming `name` unless it is `length` finite floats (>= / > min_value)."""
    if len(value) != length or not all(math.isfinite(float(x)) for x in value):
        raise ParameterError(f'{name}: need {length} finite numbers, got {list(value)}')
    if min_value is not None and any((x <= min_value) if strict else (x < min_value)
                                     for x in value):
        raise ParameterError(f'{name}: every value must be {">" if strict else ">="} '
                             f'{min_value:g}, got {list(value)}')


EXECUTORS = ('events', 'single')


def remote_call(node, srv_type, service: str, request, timeout_s: float = 5.0,
                attempts: int = 1, spin=None):
    """Call `service` from `node`: the response, or a string saying why none came. The
    request is sent up to `attempts` times, timeout_s / attempts apart (DDS can drop the
    response to a client that is not matched yet). One client, destroyed after the call
    (rclpy's AsyncParameterClient cannot be destroyed, and the clients it leaves behind, six
    per call, slow every participant's discovery). spin: None when an executor spins `node`
    elsewhere, else a spin_once of it (nodes/futures.wait_for)."""
    client = node.create_client(srv_type, service)
    try:
        if not client.wait_for_service(timeout_sec=timeout_s):
            return f'{service}: not available'
        for _ in range(attempts):
            future = client.call_async(request)
            if wait_for(future, timeout_s / attempts, spin):
                return future.result()
        return f'{service}: no answer in {timeout_s:g} s'
    finally:
        node.destroy_client(client)


def set_remote_parameters(node, target: str, values: dict, timeout_s: float = 5.0,
                          spin=None):
    """Set parameters of node `target` from `node`; returns [(successful, reason)] per
    parameter, or a string saying why no answer came."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    response = remote_call(node, SetParameters, f'/{target}/set_parameters',
                           SetParameters.Request(parameters=[
                               Parameter(k, value=v).to_parameter_msg()
                               for k, v in values.items()]), timeout_s, spin=spin)
    if isinstance(response, str):
        return response
    return [(r.successful, r.reason) for r in response.results]


def get_remote_parameters(node, target: str, names: list[str], timeout_s: float = 5.0,
                          spin=None):
    """{name: value (None: not declared)} of node `target`, or a string saying why not."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    response = remote_call(node, GetParameters, f'/{target}/get_parameters',
                           GetParameters.Request(names=names), timeout_s, spin=spin)
    if isinstance(response, str):
        return response
    return {n: parameter_value_to_python(v) for n, v in zip(names, response.values,
                                                              strict=True)}


def list_remote_parameters(node, target: str, timeout_s: float = 5.0, spin=None):
    """The names of node `target`'s parameters, or a string saying why not."""
    from rcl_interfaces.srv import ListParameters
    response = remote_call(node, ListParameters, f'/{target}/list_parameters',
                           ListParameters.Request(), timeout_s, spin=spin)
    return response if isinstance(response, str) else sorted(response.result.names)


def std_call(node, service: str, value: bool | None = None, timeout_s: float = 5.0,
             attempts: int = 1, spin=None):
    """Call a std_srvs/Trigger service (value None) or std_srvs/SetBool (value) from `node`:
    the response, or a string saying why none came (remote_call)."""
    from std_srvs.srv import SetBool, Trigger
    if value is None:
        return remote_call(node, Trigger, service, Trigger.Request(), timeout_s, attempts, spin)
    return remote_call(node, SetBool, service, SetBool.Request(data=value), timeout_s,
                       attempts, spin)


def call_trigger(node, service: str, timeout_s: float = 5.0, attempts: int = 1,
                 spin=None) -> tuple[bool, str]:
    """Call a std_srvs/Trigger service from `node`; (success, message)."""
    response = std_call(node, service, None, timeout_s, attempts, spin)
    return (False, response) if isinstance(response, str) else (response.success,
                                                                response.message)


def call_set_bool(node, service: str, value: bool, timeout_s: float = 5.0,
                  spin=None) -> tuple[bool, str]:
    """Call a std_srvs/SetBool service from `node`; (success, message)."""
    response = std_call(node, service, value, timeout_s, spin=spin)
    return (False, response) if isinstance(response, str) else (response.success,
                                                                response.message)


def make_executor(kind: str):
    """rclpy's EventsExecutor ('events') or SingleThreadedExecutor ('single')."""
    if kind == 'events':
        return EventsExecutor()
    if kind == 'single':
        return SingleThreadedExecutor()
    raise ParameterError(f'executor: must be one of {EXECUTORS}, got {kind!r}')


SHUTDOWN_RACE_S = 0.5


def spin(executor) -> None:
    """Spin until shutdown.

    The EventsExecutor of the rclpy 7.1.6 wheel never returns from spin() (not on Ctrl-C, not
    on shutdown; checked here), so it is driven with spin_once(timeout) in a loop, which
    serves the same callbacks and wakes on shutdown.
    """
    if isinstance(executor, SingleThreadedExecutor):
        try:
            executor.spin()
        except RuntimeError:
            if not shutting_down():  # see spin_once: the same race in take_message
                raise
        return
    while spin_once(executor, 0.1):
        pass


def spin_once(executor, timeout_s: float) -> bool:
    """executor.spin_once; False once the context is shut down. The wheel's EventsExecutor
    can raise "Unable to convert call argument '0' to Python object" from spin_once while the
    context shuts down (seen once in 10 min under load, on SIGINT): that is the end, not a
    crash. InvalidHandle (an entity destroyed by another thread while this one built its
    wait set; rclpy does not guard a subscription's QoS event handlers) is let go: the next
    wait set leaves the entity out."""
    if not rclpy.ok():
        return False
    try:
        executor.spin_once(timeout_sec=timeout_s)
    except InvalidHandle:
        return rclpy.ok()
    except RuntimeError:
        if not shutting_down():
            raise
        return False
    return rclpy.ok()


def shutting_down() -> bool:
    """Whether the context is (about to be) shut down. The wheel's executors raise on SIGINT
    a moment before the signal handler shuts the context down (seen in a fault campaign): the
    shutdown gets SHUTDOWN_RACE_S to show before an error counts as a crash."""
    deadline = time.monotonic() + SHUTDOWN_RACE_S
    while rclpy.ok() and time.monotonic() < deadline:
        time.sleep(0.01)
    return not rclpy.ok()


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(parent_pid: int):
    """preexec_fn: the child gets SIGTERM when its parent dies, however it dies (a SIGKILL,
    the OOM killer): it then shuts down as on Ctrl-C (the driver disables its motors)."""
    def set_death_signal() -> None:
        try:
            import ctypes
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
        except (OSError, AttributeError):
            return  # not Linux: the parent's own shutdown still applies
        if os.getppid() != parent_pid:  # the parent died before prctl took effect
            os.kill(os.getpid(), signal.SIGTERM)
    return set_death_signal


GIL_SWITCH_INTERVAL_S = 5e-4  # device threads must answer within a 1 ms cycle (default 5 ms)


def declare_executor(node) -> str:
    """The read-only `executor` parameter of a node run alone (run_node): its value."""
    return declare(node, 'executor', getattr(type(node), 'EXECUTOR', 'events'),
                   f'rclpy executor, run alone: {" | ".join(EXECUTORS)}', read_only=True)


def run_node(node_class, args=None) -> int:
    """Standard rclpy main: init, construct, spin, shutdown; bad parameters exit 2.

    The read-only parameter `executor` (events | single, default the class's EXECUTOR)
    picks the executor. The process is host-local (dds_scope) unless the class says it
    stands for the remote side (DDS_SCOPE = 'remote': remote_sim, the simulated follower).
    """
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    if getattr(node_class, 'DDS_SCOPE', 'host') == 'host':
        scope = start_host_local(node_class.NAME)
        if scope is None:
            return 2
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        executor = make_executor(declare_executor(node))
        executor.add_node(node)
        if hasattr(node, 'before_spin'):  # e.g. the mock: its executor thread real-time too
            node.before_spin()
        spin(executor)
    except ParameterError as err:
        sys.stderr.write(f'{node_class.NAME}: error: {err}\n')
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # a SIGINT / SIGTERM while the node was starting: rclpy's handler shut the context
        # down under it (its next rcl call fails); stop as on the signal, cleanly
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
