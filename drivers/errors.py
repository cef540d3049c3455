"""The drivers' narrow exception hierarchy: callers catch these, nothing broader."""


class DriverError(Exception):
    """Base of every error a driver raises. The message names the device."""


class DeviceNotFound(DriverError):
    """A configured device (port, library, server) is not there."""


class DeviceFault(DriverError):
    """A device reported a fault or stopped answering mid-run."""


class ProtocolError(DriverError):
    """Bytes from a device could not be understood (bad CRC, parity, framing)."""
