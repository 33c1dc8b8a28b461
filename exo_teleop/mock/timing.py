"""How late the emulated devices ran: the longest real-time gap between two of their events."""

import time


class GapMeter:
    """The longest time [s] between two consecutive `note()` calls: over the whole run
    (`max_s`) and since the last `take_window()` (for a diagnostics period). A gap is counted
    when the event that ends it is noted, so a stall shows in the window where it ended."""

    def __init__(self, clock=time.monotonic):
        self.clock = clock
        self.max_s = 0.0
        self._window_s = 0.0
        self._last_s = None

    def note(self, now_s: float | None = None) -> float:
        """An event now; returns the gap it ends [s] (0 for the first)."""
        now_s = self.clock() if now_s is None else now_s
        gap_s = 0.0
        if self._last_s is not None:
            gap_s = now_s - self._last_s
            self.max_s = max(self.max_s, gap_s)
            self._window_s = max(self._window_s, gap_s)
        self._last_s = now_s
        return gap_s

    def take_window(self) -> float:
        """The longest gap since the previous call (then starts a new window)."""
        window_s, self._window_s = self._window_s, 0.0
        return window_s
