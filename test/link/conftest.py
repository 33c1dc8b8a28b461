"""Fixtures of the link tests."""

from netstar import star  # noqa: F401 - a fixture, for the tests across namespaces
