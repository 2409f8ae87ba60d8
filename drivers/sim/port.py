"""Named simulated buses for the ``robokinsim://NAME`` pyserial URL handler. Importing this module makes
pyserial find that handler (it appends ``drivers.sim`` to ``serial.protocol_handler_packages``); the port
handler that opens such URLs is the production one, :class:`drivers.port.URLPortHandler`."""

from __future__ import annotations

import threading

import serial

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
