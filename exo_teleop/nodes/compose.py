"""Several nodes in one process on one executor (lower latency than one process each).

    python -m exo_teleop.nodes.compose --nodes mock_hardware,motor_driver,... \
        [--executor events|single] --ros-args --params-file bringup.yaml

Each node takes its parameters from its own section of the file (`motor_driver:
ros__parameters: ...`), as with one process each. The CAN link between mock_hardware and
motor_driver must then be the in-process `virtual` bus (the bringup sets it).
"""

import argparse
import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from .common import EXECUTORS, GIL_SWITCH_INTERVAL_S, ParameterError, make_executor, spin


def node_classes() -> dict:
    """Executable name -> node class, for every node that can be composed."""
    from .admittance import AdmittanceNode
    from .controller import ControllerNode
    from .ft_sensor import FtSensor
    from .mock_hardware import MockHardware
    from .momentum_observer import MomentumObserverNode
    from .motor_driver import MotorDriver
    from .recorder import Recorder
    from .trajectory import TrajectoryNode
    classes = [MockHardware, MotorDriver, FtSensor, MomentumObserverNode, ControllerNode,
               AdmittanceNode, TrajectoryNode, Recorder]
    try:
        from .remote_sim import RemoteSim
        from .teleop_bridge import TeleopBridge
        classes += [TeleopBridge, RemoteSim]
    except ImportError:
        pass
    return {cls.NAME: cls for cls in classes}


def main(argv=None) -> int:
    """Construct the named nodes in order, spin them on one executor, close them in reverse."""
    argv = sys.argv[1:] if argv is None else argv
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    own = argv[:len(argv) - len(ros_args)]
    parser = argparse.ArgumentParser(prog='compose', description=__doc__.split('\n')[0])
    parser.add_argument('--nodes', required=True, help='comma-separated executable names')
    parser.add_argument('--executor', choices=EXECUTORS, default='events')
    args = parser.parse_args(own)
    classes = node_classes()
    names = [n for n in args.nodes.split(',') if n]
    unknown = [n for n in names if n not in classes]
    if unknown:
        sys.stderr.write(f'compose: error: --nodes: unknown {unknown}; known {sorted(classes)}\n')
        return 2
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    rclpy.init(args=['compose', *ros_args])
    nodes = []
    try:
        executor = make_executor(args.executor)
        for name in names:
            nodes.append(classes[name]())
            executor.add_node(nodes[-1])
        spin(executor)
    except ParameterError as err:
        sys.stderr.write(f'{classes[names[len(nodes)]].NAME}: error: {err}\n')
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in reversed(nodes):
            node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
