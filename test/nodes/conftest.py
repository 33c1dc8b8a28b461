"""Fixtures of the node tests."""

from netns import two_hosts  # noqa: F401 - a fixture, for test_two_hosts and the capture
