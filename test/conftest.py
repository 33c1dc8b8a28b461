"""Shared test set-up: loopback-only ROS environment and a private domain per test session."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 80))
os.environ.setdefault('MPLBACKEND', 'Agg')
sys.path.insert(0, str(Path(__file__).parent))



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
