"""config/<node>.yaml hold every node's defaults (each node built, its declared defaults
compared), and every name in the bringup files is a declared parameter."""

import pytest
import yaml
from rclpy.parameter import Parameter
from repo_paths import REPO

from exo_teleop.nodes.compose import node_classes
from exo_teleop.tools.bringup import flatten, session_config

# deterministic: each node is built without devices (tools/interfaces.hardware_safe: virtual
# CAN, ports the system picks, normal scheduling) and only its declarations are read
NODES = ('admittance', 'controller', 'ft_sensor', 'mock_hardware', 'momentum_observer',
         'motor_driver', 'recorder', 'remote_sim', 'rt_loop', 'teleop_bridge', 'trajectory')


def code_defaults(name: str, tmp_path) -> dict:
    """The defaults node `name` declares (nodes.common.declare keeps them), built without
    devices."""
    from exo_teleop.tools.interfaces import hardware_safe
    parameters = [Parameter(k, value=v) for k, v in hardware_safe(name, tmp_path).items()]
    if name == 'rt_loop':
        from exo_teleop.nodes.intra import IntraProcess
        from exo_teleop.nodes.loop_node import LoopNode
        node = LoopNode(IntraProcess(), parameter_overrides=parameters)
    else:
        from exo_teleop.nodes.common import declare_executor
        node = node_classes()[name](parameter_overrides=parameters)
        declare_executor(node)  # run alone, run_node declares it
    try:
        return dict(node.declared_defaults)
    finally:
        node.close()
        node.destroy_node()


@pytest.mark.parametrize('name', NODES)
def test_node_file_holds_every_declared_default(ros, name, tmp_path):
    text = yaml.safe_load((REPO / 'config' / f'{name}.yaml').read_text())
    values = flatten(text['/**']['ros__parameters'])
    defaults = code_defaults(name, tmp_path)
    missing = set(defaults) - set(values) - ({'output'} if name == 'recorder' else set())
    assert not missing, f'{name}.yaml lacks {sorted(missing)}'
    for key, value in values.items():
        assert key in defaults, f'{name}.yaml: {key} is not a parameter of {name}'
        got = defaults[key]
        got = got.tolist() if hasattr(got, 'tolist') else got
        assert (list(got) if isinstance(value, list) else got) == value, key


@pytest.mark.parametrize('config', ['bringup.yaml', 'demo.yaml', 'rig.yaml'])
def test_bringup_files_name_only_declared_parameters(ros, config, tmp_path):
    """As `exo-teleop bringup --config` reads them (the rig's file with its rig_check section
    set aside)."""
    for name, values in session_config(str(REPO / 'config' / config)).items():
        defaults = code_defaults(name, tmp_path)
        unknown = sorted(set(values) - set(defaults))
        assert not unknown, f'{config}: {name} has no parameters {unknown}'


def test_a_session_config_refuses_a_section_that_is_neither_a_node_nor_the_rig_check(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('rig_chek:\n  ros__parameters:\n    hold_s: 2.0\n')
    with pytest.raises(ValueError, match="no node 'rig_chek'"):
        session_config(str(path))
