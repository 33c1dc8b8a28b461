"""rclpy context per test module."""

import pytest
import rclpy


@pytest.fixture(scope='module')
def ros():
    rclpy.init()
    yield
    rclpy.shutdown()
