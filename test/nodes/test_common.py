"""nodes/common.py helpers that talk to other nodes."""

import rclpy
from ros_helpers import Graph

from exo_teleop.nodes.common import set_remote_parameters


def test_set_remote_parameters_sets_answers_and_leaves_no_client(ros):
    target = rclpy.create_node('target_node')
    target.declare_parameter('gain', 1.0)
    caller = rclpy.create_node('caller_node')
    graph = Graph(target, caller)
    try:
        for value in (2.5, 3.5, 4.5):  # repeated, as a fault campaign does
            assert set_remote_parameters(caller, 'target_node', {'gain': value}) == \
                [(True, '')]
            assert target.get_parameter('gain').value == value
        results = set_remote_parameters(caller, 'target_node', {'gain': 'text'})
        assert len(results) == 1 and results[0][0] is False  # wrong type, refused by rclpy
        assert list(caller.clients) == []  # nothing left behind (AsyncParameterClient: 6 each)
        missing = set_remote_parameters(caller, 'no_such_node', {'gain': 1.0}, timeout_s=0.3)
        assert isinstance(missing, str) and 'no_such_node' in missing
    finally:
        graph.close()
