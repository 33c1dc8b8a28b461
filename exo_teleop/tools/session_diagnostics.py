"""What a recorded session's /diagnostics say about how it ran: one walk over the bag.

A motor_driver fault 'motor N (...) silent for X ms' is *starved* (the emulation's, not the
driver's) when the emulated motors themselves gave no reply for at least STARVED_FRACTION of
X in real time (mock_hardware's `can_reply_window_max_gap_ms`): the driver counts silence only
over its own on-schedule time, so X ms counted means at least X ms without a reply on the
wire; if the emulation sent none for that long, the host starved the mock (a 2-core host can
stop one core while the other runs), and a real motor would have been silent too. Any other
fault is the driver's.
"""

import math
import re
from dataclasses import dataclass, field

SILENT_FAULT = re.compile(r'silent for (\d+) ms')  # motor_driver._check_faults' message
STARVED_FRACTION = 0.8  # loopback jitter between the mock's send and the driver's read


@dataclass
class SessionDiagnostics:
    """The diagnostics of a bag within a window [start_s, end_s) of header stamps (Unix s)."""

    loop: list[dict] = field(default_factory=list)  # every 'rt_loop: loop' key/values
    faults: list[str] = field(default_factory=list)  # distinct motor_driver ERROR messages
    plant_dropped: float | None = None  # fraction of the mock's plant steps dropped (None: none)
    reply_gap_ms: float | None = None  # the longest the emulated motors gave no reply [ms]
    driver_stale: float | None = None  # fraction of the driver's cycles without a fresh command

    def starved_faults(self) -> list[str]:
        """The silence faults the emulation's own silence explains (module docstring)."""
        starved = []
        for fault in self.faults:
            match = SILENT_FAULT.search(fault)
            if match and self.reply_gap_ms is not None and \
                    self.reply_gap_ms >= STARVED_FRACTION * int(match.group(1)):
                starved.append(fault)
        return starved

    def driver_faults(self) -> list[str]:
        """The faults that are the driver's (every fault but the starved ones)."""
        starved = self.starved_faults()
        return [f for f in self.faults if f not in starved]


def read_session_diagnostics(bag: str, start_s: float = 0.0, end_s: float = math.inf,
                             messages: list | None = None) -> SessionDiagnostics:
    """SessionDiagnostics of `bag` over [start_s, end_s) (the loop's: every message);
    `messages`: the bag's, already read (read_messages), to read it only once."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.serialization import deserialize_message

    from ..bag.reader import read_messages
    out = SessionDiagnostics()
    plant, gaps, stale, rates = [], [], [], []
    for m in read_messages(str(bag)) if messages is None else messages:
        if m.topic != '/diagnostics':
            continue
        msg = deserialize_message(m.data, DiagnosticArray)
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        inside = start_s <= stamp < end_s
        for s in msg.status:
            values = {kv.key: kv.value for kv in s.values}
            if s.name == 'rt_loop: loop':
                out.loop.append(values)
            elif not inside:
                continue
            elif s.name == 'mock_hardware: plant':
                plant.append((int(values['steps']), int(values['dropped_steps'])))
                if 'can_reply_window_max_gap_ms' in values:
                    gaps.append(float(values['can_reply_window_max_gap_ms']))
            elif s.name.startswith('motor_driver: bus') and 'stale_cycles' in values:
                stale.append((stamp, int(values['stale_cycles'])))
            elif s.name == 'motor_driver: loop' and 'loop_rate_hz' in values:
                rates.append(float(values['loop_rate_hz']))
            if s.name.startswith('motor_driver') and s.level == DiagnosticStatus.ERROR and \
                    s.message not in out.faults:
                out.faults.append(s.message)
    if len(plant) >= 2:
        steps, drops = plant[-1][0] - plant[0][0], plant[-1][1] - plant[0][1]
        out.plant_dropped = drops / max(steps + drops, 1)
    out.reply_gap_ms = max(gaps) if gaps else None
    if len(stale) >= 2 and rates:
        cycles = sum(rates) / len(rates) * (stale[-1][0] - stale[0][0])
        out.driver_stale = (stale[-1][1] - stale[0][1]) / max(cycles, 1.0)
    return out
