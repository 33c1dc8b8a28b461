"""Shared node helpers: parameter declaration with descriptors, JointState conversion, main()."""

import math
import sys

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from ..core.tables import JOINT_NAMES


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
        return node.declare_parameter(name, default, descriptor).value
    except (InvalidParameterValueException, InvalidParameterTypeException) as err:
        raise ParameterError(f'{name}: {err}') from err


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


GIL_SWITCH_INTERVAL_S = 5e-4  # device threads must answer within a 1 ms cycle (default 5 ms)


def run_node(node_class, args=None) -> int:
    """Standard rclpy main: init, construct, spin, shutdown; bad parameters exit 2."""
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    rclpy.init(args=args)
    node = None
    try:
        # rclpy.experimental.EventsExecutor (7.1.6 wheel) holds the GIL while it waits: with the
        # device threads of these nodes it hangs (checked here), so the stock executor is used.
        executor = SingleThreadedExecutor()
        node = node_class()
        executor.add_node(node)
        executor.spin()
    except ParameterError as err:
        sys.stderr.write(f'{node_class.NAME}: error: {err}\n')
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
