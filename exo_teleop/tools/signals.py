"""Ending a command-line tool on Ctrl-C / SIGINT / SIGTERM."""

import signal


def stop_requested() -> list:
    """A list that gets an entry on SIGINT or SIGTERM (handlers installed now); loop while it
    is empty. Its own SIGINT handler, not Python's KeyboardInterrupt: started in the background
    by a non-interactive shell (`cmd &`, CI scripts) a process inherits SIGINT ignored, and
    Python then raises nothing for it; an interrupt inside a C call (deserialize_message) also
    surfaced as another exception."""
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda received, _frame: stop.append(received))
    return stop
