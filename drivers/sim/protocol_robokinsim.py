"""pyserial URL handler ``robokinsim://NAME``: a serial port whose other end is the in-process :class:`SimBus`
registered under NAME (see :func:`drivers.sim.port.register`).

The bus answers synchronously inside :meth:`Serial.write`, so the SDK's busy-polling reader finds the reply
at once and no simulator thread competes with it for the interpreter; with wire timing on, the reply bytes
become readable only when they would have crossed the wire.
"""

from __future__ import annotations

import urllib.parse
from collections import deque

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from drivers.sim import port as registry


class Serial(SerialBase):
    """A serial port wired to a simulated bus."""

    BAUDRATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000)

    def __init__(self, *args, **kwargs) -> None:
        self._bus = None
        self._pending: deque[tuple[float, bytes]] = deque()
        super().__init__(*args, **kwargs)

    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        self._bus = self.from_url(self._port)
        self.is_open = True
        self._pending.clear()

    def from_url(self, url: str):
        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "robokinsim":
            raise SerialException(f"expected a URL robokinsim://NAME, got {url!r}")
        name = parts.netloc or parts.path.lstrip("/")
        bus = registry.lookup(name)
        if bus is None:
            raise SerialException(f"no simulated bus named {name!r} (known: {', '.join(registry.names()) or 'none'})")
        return bus

    def _reconfigure_port(self) -> None:
        pass

    def close(self) -> None:
        self.is_open = False
        self._pending.clear()

    def _ready(self) -> bytes:
        if not self._pending:
            return b""
        now = self._bus.clock.now()
        out = bytearray()
        while self._pending and self._pending[0][0] <= now:
            out += self._pending.popleft()[1]
        if out:
            self._pending.appendleft((now, bytes(out)))
        return bytes(out)

    @property
    def in_waiting(self) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        return len(self._ready())

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise PortNotOpenError()
        ready = self._ready()
        if not ready:
            return b""
        self._pending.popleft()
        if len(ready) > size:
            self._pending.appendleft((0.0, ready[size:]))
            return ready[:size]
        return ready

    def write(self, data: bytes) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        data = bytes(data)
        self._pending.extend(self._bus.feed(data, float(self._baudrate)))
        return len(data)

    def reset_input_buffer(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        now = self._bus.clock.now()
        # bytes already on the wire are gone; bytes still to come (a reply under way) will arrive
        while self._pending and self._pending[0][0] <= now:
            self._pending.popleft()

    def reset_output_buffer(self) -> None:
        pass

    def flush(self) -> None:
        pass
