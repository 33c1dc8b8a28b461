"""Shared test set-up: loopback-only ROS environment and a private domain per test session."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 80))
WORKER = os.environ.get('PYTEST_XDIST_WORKER')  # gw0, gw1, ... under `pytest -n N`
if WORKER:  # a domain of its own per worker (an experiment's job k adds k: room for 9)
    os.environ['ROS_DOMAIN_ID'] = str(
        (int(os.environ['ROS_DOMAIN_ID']) + 10 * (1 + int(WORKER[2:]))) % 100)
os.environ.setdefault('MPLBACKEND', 'Agg')
sys.path.insert(0, str(Path(__file__).parent))



def pytest_collection_modifyitems(config, items):
    """Lockstep sessions first (the longest tests: workers of `pytest -n` share them out
    before the short ones fill the gaps)."""
    items.sort(key=lambda item: item.get_closest_marker('lockstep') is None)


RERUN_REASONS = []  # (test id, the failure's last lines) of each attempt `--reruns` repeated
RERUN_REASON_CHARS = 2500


def pytest_runtest_logreport(report):
    """Keep why a test was rerun (pytest-rerunfailures prints only its name)."""
    if report.outcome == 'rerun':
        RERUN_REASONS.append((report.nodeid, report.longreprtext[-RERUN_REASON_CHARS:]))


def pytest_terminal_summary(terminalreporter):
    for nodeid, text in RERUN_REASONS:
        terminalreporter.write_sep('-', f'why {nodeid} was rerun (its last lines)')
        terminalreporter.write_line(text)


@pytest.fixture
def rng():
    """A seeded generator so every failure can be reproduced."""
    return np.random.default_rng(1234)



@pytest.fixture(scope='module')
def ros():
    """An rclpy context for the module's node tests."""
    import rclpy
    rclpy.init()
    yield
    rclpy.shutdown()
