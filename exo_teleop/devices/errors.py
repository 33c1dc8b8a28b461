"""One exception hierarchy for every device (like python-can's CanError family)."""


class DeviceError(Exception):
    """Base of every device error."""


class DeviceConfigError(DeviceError, ValueError):
    """A device parameter is invalid (the message names it)."""


class MalformedFrameError(DeviceError, ValueError):
    """A CAN frame or UDP packet does not have the expected layout."""


class DeviceTimeoutError(DeviceError, TimeoutError):
    """A device did not answer in time."""


class DeviceIOError(DeviceError, OSError):
    """A transport failed under a running device (a CAN bus or a socket gone); the message
    names the channel."""
