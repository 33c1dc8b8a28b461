"""Waiting for an rclpy future without an executor of one's own (no numpy, no node)."""

import time


def wait_for(future, timeout_s: float, spin=None) -> bool:
    """Wait until `future` is done, at most timeout_s [s]; between looks call spin() (a
    spin_once of a node that nothing else spins), else sleep 10 ms (an executor spins it
    elsewhere). Whether it is done."""
    deadline = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < deadline:
        if spin is None:
            time.sleep(0.01)
        else:
            spin()
    return future.done()
