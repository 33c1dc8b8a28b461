"""The loop's cycle, declared: the order of the composed nodes (`rt_loop.chain`) and the inputs
a node takes from a node after it (`rt_loop.previous_cycle`, `rt_loop.at_write`), checked
against what the composed nodes publish and subscribe (nodes/compose.py, at start).

One joint state carries the cycle: a composed publish hands the message to the composed
subscribers depth-first in the order they were made, which is the order the nodes are built
in: the chain's. So a node's input from a node earlier in the chain is this cycle's; from a
node later in it, it is the previous cycle's value, unless the node takes it only after the
chain (the driver sends the command it got at the write stage). Both kinds must be declared
as `node:topic`; any other input from later in the chain is refused, naming the topic and
both nodes. Pure Python: no rclpy here.
"""

DEFAULT_CHAIN = ('mock_hardware', 'motor_driver', 'ft_sensor', 'momentum_observer',
                 'admittance', 'trajectory', 'controller', 'teleop_bridge', 'recorder')
DEFAULT_PREVIOUS_CYCLE = ('controller:/teleop/feedback_torque',)  # the bridge runs after it
DEFAULT_AT_WRITE = ('motor_driver:/exo/command',)


class ChainError(ValueError):
    """A chain that does not fit the composed nodes (the message says which and how)."""


def parse_declared(name: str, entries) -> set[tuple[str, str]]:
    """{(node, topic)} of `node:/topic` entries ('' skipped); ChainError naming `name`."""
    out = set()
    for entry in entries:
        if not entry:
            continue
        node, sep, topic = entry.partition(':')
        if not sep or not node or not topic.startswith('/'):
            raise ChainError(f'{name}: {entry!r} is not node:/topic')
        out.add((node, topic))
    return out


def ordered(names: list[str], chain) -> list[str]:
    """`names` in the chain's order; ChainError for a name the chain does not have."""
    chain = list(chain)
    missing = [n for n in names if n not in chain]
    if missing:
        raise ChainError(f'chain: {missing} composed but not in the chain {chain}')
    repeated = sorted({n for n in chain if chain.count(n) > 1})
    if repeated:
        raise ChainError(f'chain: {repeated} more than once')
    return sorted(names, key=chain.index)


def check(edges, chain, previous_cycle=(), at_write=()) -> None:
    """edges: (consumer, topic, producer) of every composed input; ChainError naming every
    input from a node at or after the consumer's place that is not declared."""
    chain = list(chain)
    declared = set(previous_cycle) | set(at_write)
    wrong = []
    for consumer, topic, producer in sorted(set(edges)):
        if producer == consumer or producer not in chain or consumer not in chain:
            continue
        if chain.index(producer) < chain.index(consumer) or (consumer, topic) in declared:
            continue
        wrong.append(f'{consumer} reads {topic} within the cycle, but {producer}, which '
                     f'publishes it, comes after it (move {producer} before {consumer}, or '
                     f'declare {consumer}:{topic} in previous_cycle)')
    if wrong:
        raise ChainError(f'chain {chain}: ' + '; '.join(wrong))
