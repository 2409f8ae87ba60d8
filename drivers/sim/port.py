"""Named simulated buses for the ``robokinsim://NAME`` pyserial URL handler, and an SDK PortHandler for them."""

from __future__ import annotations

import threading

import serial
from dynamixel_sdk import PortHandler

_BUSES: dict = {}
_LOCK = threading.Lock()

if "drivers.sim" not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append("drivers.sim")


def register(name: str, bus) -> str:
    """Make ``bus`` reachable as ``robokinsim://name``; returns that URL."""
    with _LOCK:
        _BUSES[name] = bus
    return f"robokinsim://{name}"


def unregister(name: str) -> None:
    with _LOCK:
        _BUSES.pop(name, None)


def lookup(name: str):
    with _LOCK:
        return _BUSES.get(name)


def names() -> list[str]:
    with _LOCK:
        return sorted(_BUSES)


class URLPortHandler(PortHandler):
    """dynamixel-sdk's PortHandler, opening its port with ``serial.serial_for_url`` so that pyserial URL
    handlers (``robokinsim://``, ``loop://``, ``rfc2217://``) work under the unchanged packet handlers. A plain
    device path opens exactly as the SDK's own class does."""

    def setupPort(self, cflag_baud):  # noqa: N802 - the SDK's name
        if self.is_open:
            self.closePort()
        self.ser = serial.serial_for_url(self.port_name, baudrate=self.baudrate, bytesize=serial.EIGHTBITS,
                                         timeout=0)
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True
