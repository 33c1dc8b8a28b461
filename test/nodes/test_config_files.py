"""config/*.yaml hold the nodes' defaults, and every name in them is a declared parameter."""

import pytest
import yaml
from rclpy.parameter import Parameter
from repo_paths import REPO

from exo_teleop.nodes.compose import node_classes
from exo_teleop.tools.bringup import flatten, load_config

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

CONTROL_NODES = ('momentum_observer', 'controller', 'admittance', 'trajectory')
HARDWARE_SAFE = {  # overrides so a node can be built here without hardware
    'motor_driver': {'can_interface': 'virtual', 'can_channel': 'config_test'},
    'mock_hardware': {'can_interface': 'virtual', 'can_channel': 'config_test_mock',
                      'elbow.port': 0, 'hand.port': 0},
}


def declared(name: str, **overrides) -> dict:
    parameters = [Parameter(k, value=v) for k, v in overrides.items()]
    if name == 'rt_loop':
        from exo_teleop.nodes.intra import IntraProcess
        from exo_teleop.nodes.loop_node import LoopNode
        node = LoopNode(IntraProcess(), parameter_overrides=parameters)
    else:
        node = node_classes()[name](parameter_overrides=parameters)
    try:
        return {n: p.value for n, p in node._parameters.items()}
    finally:
        node.close()
        node.destroy_node()


@pytest.mark.parametrize('name', CONTROL_NODES)
def test_node_file_equals_the_declared_defaults(ros, name):
    text = yaml.safe_load((REPO / 'config' / f'{name}.yaml').read_text())
    values = flatten(text['/**']['ros__parameters'])
    defaults = declared(name)
    for key, value in values.items():
        assert key in defaults, f'{name}.yaml: {key} is not a parameter of {name}'
        got = defaults[key]
        assert (list(got) if isinstance(value, list) else got) == value, key


@pytest.mark.parametrize('config', ['bringup.yaml', 'demo.yaml'])
def test_bringup_files_name_only_declared_parameters(ros, config):
    for name, values in load_config(str(REPO / 'config' / config)).items():
        defaults = declared(name, **HARDWARE_SAFE.get(name, {}))
        unknown = sorted(set(values) - set(defaults))
        assert not unknown, f'{config}: {name} has no parameters {unknown}'
