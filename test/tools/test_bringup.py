"""The bringup's supervisor, without a session: what it reports of the graph's diagnostics."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from exo_teleop.tools.supervisor import DiagnosticsBook

ERROR, OK = DiagnosticStatus.ERROR, DiagnosticStatus.OK


def supervisor() -> DiagnosticsBook:
    return DiagnosticsBook()  # the bringup client's diagnostics bookkeeping, without a node


def array(*statuses: tuple[str, bytes, str]) -> DiagnosticArray:
    return DiagnosticArray(status=[DiagnosticStatus(name=n, level=level, message=m)
                                   for n, level, m in statuses])


def test_a_latched_fault_on_four_statuses_is_reported_once_each_not_every_second():
    s = supervisor()
    joints = ('shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow')
    fault = [(f'motor_driver: {j}', ERROR, 'motor 1 (shoulder_1) silent for 101 ms')
             for j in joints]
    for _ in range(5):  # a latched fault: the same array once a second
        s.take(array(*fault, ('ft_sensor: hand', OK, 'streaming')))
    assert s.errors == [f'motor_driver: {j}: motor 1 (shoulder_1) silent for 101 ms'
                        for j in joints]


def test_a_changed_message_and_a_fault_that_comes_back_are_new_lines():
    s = supervisor()
    for level, message in ((ERROR, 'stale: no data'), (ERROR, 'stale: no data'),
                           (ERROR, 'saturated'), (OK, 'streaming'), (ERROR, 'saturated')):
        s.take(array(('ft_sensor: hand', level, message)))
    assert s.errors == ['ft_sensor: hand: stale: no data', 'ft_sensor: hand: saturated',
                        'ft_sensor: hand: saturated']
    s.forget_errors()  # the start-up's: a status still in ERROR afterwards is new again
    s.take(array(('ft_sensor: hand', ERROR, 'saturated')))
    assert s.errors == ['ft_sensor: hand: saturated']
