"""The loop's declared cycle (nodes/chain.py): the order the composed nodes are built in, and
the check of every composed input against it; end to end in lockstep: a permuted --nodes
list gives the same commands, and a chain with the controller before the observer is refused
at start."""

import subprocess
import sys

import pytest

from exo_teleop.nodes import chain

# the composed inputs of the default session, by hand from the nodes' subscriptions
# (consumer, topic, producer)
DEFAULT_EDGES = [
    ('momentum_observer', '/exo/joint_states', 'motor_driver'),
    ('momentum_observer', '/exo/ft/hand', 'ft_sensor'),
    ('momentum_observer', '/exo/ft/elbow', 'ft_sensor'),
    ('admittance', '/exo/joint_states', 'motor_driver'),
    ('admittance', '/exo/external_torque', 'momentum_observer'),
    ('controller', '/exo/joint_states', 'motor_driver'),
    ('controller', '/exo/reference', 'admittance'),
    ('controller', '/exo/observer/friction', 'momentum_observer'),
    ('controller', '/teleop/feedback_torque', 'teleop_bridge'),
    ('teleop_bridge', '/exo/joint_states', 'motor_driver'),
    ('motor_driver', '/exo/command', 'controller'),
    ('recorder', '/exo/command', 'controller'),
]
DECLARED = {'previous_cycle': chain.parse_declared('p', chain.DEFAULT_PREVIOUS_CYCLE),
            'at_write': chain.parse_declared('w', chain.DEFAULT_AT_WRITE)}


def test_the_default_chain_fits_the_default_graph():
    chain.check(DEFAULT_EDGES, chain.DEFAULT_CHAIN, **DECLARED)


def test_the_build_order_is_the_chains_whatever_the_order_given():
    names = ['recorder', 'controller', 'motor_driver', 'admittance', 'momentum_observer']
    assert chain.ordered(names, chain.DEFAULT_CHAIN) == [
        'motor_driver', 'momentum_observer', 'admittance', 'controller', 'recorder']
    with pytest.raises(chain.ChainError, match=r"\['remote_sim'\] composed but not in"):
        chain.ordered(['remote_sim'], chain.DEFAULT_CHAIN)
    with pytest.raises(chain.ChainError, match='more than once'):
        chain.ordered(['controller'], ['controller', 'controller'])


def test_an_input_from_later_in_the_chain_is_refused_naming_the_topic_and_both_nodes():
    swapped = list(chain.DEFAULT_CHAIN)
    i, j = swapped.index('momentum_observer'), swapped.index('controller')
    swapped[i], swapped[j] = swapped[j], swapped[i]
    with pytest.raises(chain.ChainError) as err:
        chain.check(DEFAULT_EDGES, swapped, **DECLARED)
    text = str(err.value)
    assert 'controller reads /exo/observer/friction' in text and 'momentum_observer' in text
    # undeclared, the bridge's feedback (read by the controller before the bridge runs) is
    # refused too
    with pytest.raises(chain.ChainError, match='/teleop/feedback_torque'):
        chain.check(DEFAULT_EDGES, chain.DEFAULT_CHAIN, at_write=DECLARED['at_write'])


def test_a_declaration_that_is_not_node_colon_topic_is_refused_naming_the_parameter():
    with pytest.raises(chain.ChainError, match="previous_cycle: 'controller' is not"):
        chain.parse_declared('previous_cycle', ['controller'])


PERMUTED = '''
import sys
from exo_teleop.tools import bringup, cli
plan = bringup.plan
bringup.plan = lambda args, config: list(reversed(plan(args, config)))
sys.exit(cli.main(sys.argv[1:]))
'''


def lockstep(tmp_path, name: str, *args: str, permuted: bool = False):
    bag, logs = tmp_path / f'{name}_bag', tmp_path / f'{name}_logs'
    argv = ['bringup', '--lockstep', '--rate', '0', '--duration', '1.5', '--record', str(bag),
            '--log-dir', str(logs), *args]
    prefix = [sys.executable, '-c', PERMUTED] if permuted else \
        [sys.executable, '-m', 'exo_teleop.tools.cli']
    result = subprocess.run(prefix + argv, capture_output=True, text=True, timeout=240)
    return result, bag, logs


def commands(bag) -> list[bytes]:
    from exo_teleop.bag.reader import read_messages
    return [m.data for m in read_messages(bag) if m.topic == '/exo/command']


def test_a_permuted_node_list_gives_the_same_commands_in_lockstep(tmp_path):
    plain, bag_a, logs_a = lockstep(tmp_path, 'plain')
    assert plain.returncode == 0, plain.stdout[-2000:] + plain.stderr[-2000:]
    permuted, bag_b, logs_b = lockstep(tmp_path, 'permuted', permuted=True)
    assert permuted.returncode == 0, permuted.stdout[-2000:] + permuted.stderr[-2000:]
    said = [line for line in permuted.stdout.splitlines() if line.startswith('bringup: lockstep:')]
    assert said and said[0].split()[2].startswith('recorder,'), said  # it was given reversed
    a, b = commands(bag_a), commands(bag_b)
    assert len(a) > 1000 and a == b, (len(a), len(b))


def test_a_chain_with_the_controller_before_the_observer_is_refused_at_start(tmp_path):
    swapped = list(chain.DEFAULT_CHAIN)
    i, j = swapped.index('momentum_observer'), swapped.index('controller')
    swapped[i], swapped[j] = swapped[j], swapped[i]
    result, _, logs = lockstep(tmp_path, 'swapped', '--set',
                               f'rt_loop.chain=[{",".join(swapped)}]')
    assert result.returncode != 0
    text = (logs / 'compose.log').read_text()
    assert 'rt_loop: error: chain [' in text, text[-2000:]
    assert 'controller reads /exo/observer/friction within the cycle, but momentum_observer' \
        in text, text[-2000:]
