"""The bringup's supervisor, without a session: what it reports of the graph's diagnostics."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from exo_teleop.tools.bringup import Supervisor

ERROR, OK = DiagnosticStatus.ERROR, DiagnosticStatus.OK


def supervisor() -> Supervisor:
    s = Supervisor.__new__(Supervisor)  # no node: only its diagnostics bookkeeping
    s.errors, s._in_error = [], {}
    return s


def array(*statuses: tuple[str, bytes, str]) -> DiagnosticArray:
    return DiagnosticArray(status=[DiagnosticStatus(name=n, level=level, message=m)
                                   for n, level, m in statuses])


def test_a_latched_fault_on_four_statuses_is_reported_once_each_not_every_second():
    s = supervisor()
    joints = ('shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow')
    fault = [(f'motor_driver: {j}', ERROR, 'motor 1 (shoulder_1) silent for 101 ms')
             for j in joints]
    for _ in range(5):  # a latched fault: the same array once a second
        s._on_diagnostics(array(*fault, ('ft_sensor: hand', OK, 'streaming')))
    assert s.errors == [f'motor_driver: {j}: motor 1 (shoulder_1) silent for 101 ms'
                        for j in joints]


def test_a_changed_message_and_a_fault_that_comes_back_are_new_lines():
    s = supervisor()
    for level, message in ((ERROR, 'stale: no data'), (ERROR, 'stale: no data'),
                           (ERROR, 'saturated'), (OK, 'streaming'), (ERROR, 'saturated')):
        s._on_diagnostics(array(('ft_sensor: hand', level, message)))
    assert s.errors == ['ft_sensor: hand: stale: no data', 'ft_sensor: hand: saturated',
                        'ft_sensor: hand: saturated']
    s.forget_errors()  # the start-up's: a status still in ERROR afterwards is new again
    s._on_diagnostics(array(('ft_sensor: hand', ERROR, 'saturated')))
    assert s.errors == ['ft_sensor: hand: saturated']


def test_separate_data_path_runs_between_the_link_and_the_emulated_devices():
    """--topology separate: the data path's processes SCHED_FIFO above the teleop link and
    the simulated follower, below the emulator and the driver's loop thread (the priorities
    the shipped config gives those)."""
    import yaml
    from repo_paths import REPO

    from exo_teleop.tools import bringup
    config = yaml.safe_load((REPO / 'config' / 'bringup.yaml').read_text())
    emulator = config['mock_hardware']['ros__parameters']['thread_priority']
    driver = config['motor_driver']['ros__parameters']['thread_priority']
    from exo_teleop.nodes.teleop_bridge import LINK_PRIORITY  # its parameter's default
    link = LINK_PRIORITY
    for name in ('controller', 'momentum_observer', 'admittance', 'ft_sensor', 'teleop_bridge'):
        assert link < bringup.child_priority(name) < emulator < driver, name
    assert bringup.child_priority('remote_sim') < link
    for name in ('mock_hardware', 'motor_driver', 'recorder'):  # their own threads' params
        assert bringup.child_priority(name) == 0, name
