"""Which motor faults the emulation's own silence explains (hand values)."""

from exo_teleop.tools.session_diagnostics import SessionDiagnostics

SILENT = 'motor 1 (shoulder_1) silent for 102 ms'
ERROR = 'motor 3 (shoulder_3) error 1: over-temperature'


def test_a_silence_is_starved_only_when_the_emulated_motors_were_silent_as_long():
    # 102 ms counted by the driver; the mock gave no reply for 130 ms: the host starved it
    diag = SessionDiagnostics(faults=[SILENT, ERROR], reply_gap_ms=130.0)
    assert diag.starved_faults() == [SILENT]
    assert diag.driver_faults() == [ERROR]  # an error code is never the host's
    # the mock answered at least every 12 ms: the silence is the driver's (a false trip)
    assert SessionDiagnostics(faults=[SILENT], reply_gap_ms=12.0).driver_faults() == [SILENT]
    # 0.8 x 102 = 81.6 ms is the least gap that explains it
    assert SessionDiagnostics(faults=[SILENT], reply_gap_ms=81.0).driver_faults() == [SILENT]
    assert SessionDiagnostics(faults=[SILENT], reply_gap_ms=82.0).driver_faults() == []
    # no mock in the bag (real motors): every fault is the driver's
    assert SessionDiagnostics(faults=[SILENT]).driver_faults() == [SILENT]
