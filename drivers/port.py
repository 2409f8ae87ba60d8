"""The production serial port: dynamixel-sdk's PortHandler, opened through ``serial.serial_for_url``.

A plain device path (``/dev/ttyUSB0``, a ``robokin sim-bus`` link) opens exactly as the SDK's own class opens
it; a pyserial URL (``rfc2217://``, ``socket://``, ``loop://``, or ``robokinsim://NAME`` once
:mod:`drivers.sim.port` has registered its handler) works under the unchanged packet handlers. Nothing here
imports the simulator.

The SDK's receive loops never call a reply lost while its bytes are waiting (see :meth:`isPacketTimeout`).
Every operation on the open port turns what the OS or pyserial raises (a vanished USB device, a closed pty, a
permission change: ``SerialException``, ``OSError``, ``termios.error``) into one :class:`PortError` naming the
port, so that no such error escapes the drivers as a traceback.

One master per bus: the port is locked (:class:`drivers.port_lock.PortLock`) before it is opened and stays
locked until :meth:`URLPortHandler.closePort`, across baud-rate changes; a device path is opened with pyserial's
``exclusive=True`` as well. A second opener gets :class:`PortBusyError` before it has sent a byte.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import select
import time
from collections.abc import Callable
from typing import TypeVar

import serial
from dynamixel_sdk import PortHandler

from drivers.errors import PortError, PortMissingError
from drivers.port_lock import PortLock, busy_error

try:
    import termios

    _OS_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, termios.error)
except ImportError:  # Windows
    _OS_ERRORS = (serial.SerialException, OSError)

T = TypeVar("T")

SPIN_S = 0.001
"""How long the SDK's receive loop may poll for a reply before it waits on the port instead (s)."""

POLL_S = 0.0005
"""How often a reply is looked for on a port without a file descriptor to wait on (s): at most this much later
than it arrived, against a core spun for the whole wait."""


def open_failure(port_name: str, exc: BaseException) -> PortError:
    """The one error for a port the OS or pyserial would not open: the OS's reason once (pyserial repeats the
    errno and the path inside its message); a path that does not exist is a :class:`PortMissingError`."""
    errno_ = getattr(exc, "errno", None)
    if errno_ == errno.ENOENT:
        return PortMissingError(f"cannot open {port_name}: no such device", port_name)
    reason = os.strerror(errno_) if isinstance(errno_, int) else str(exc)
    return PortError(f"cannot open {port_name}: {reason}")


class URLPortHandler(PortHandler):
    """dynamixel-sdk's PortHandler, opening its port with ``serial.serial_for_url``; I/O errors → PortError;
    the port locked for as long as it is open (a second opener: :class:`PortBusyError`).

    ``exclusive=False`` is for an observer beside the bus's master — a test reading a simulated servo's
    registers with the unchanged SDK while a session holds the bus: it takes no lock and ignores the master's.
    Nothing in robokin's verbs opens a port that way."""

    def __init__(self, port_name: str, exclusive: bool = True) -> None:
        super().__init__(port_name)
        self.exclusive = exclusive
        self.lock = PortLock(port_name)

    def _io(self, what: str, fn: Callable[[], T]) -> T:
        if self.ser is None:
            raise PortError(f"{self.port_name}: the port is closed")
        try:
            return fn()
        except _OS_ERRORS as exc:
            raise PortError(f"{self.port_name}: {what} failed ({exc.__class__.__name__}: {exc}); "
                            "was the adapter unplugged or the port closed?") from None

    def setupPort(self, cflag_baud):  # noqa: N802 - the SDK's name
        """(Re)open the port at ``self.baudrate``. The SDK calls this on every baud-rate change; the lock is
        taken on the first call and kept through the reopenings."""
        if self.is_open:
            self.ser.close()  # not closePort(): that would let go of the lock between two baud rates
            self.is_open = False
        newly_locked = self.exclusive and not self.lock.held
        if newly_locked:
            self.lock.acquire()
        device = self.exclusive and "://" not in self.port_name
        try:
            self.ser = serial.serial_for_url(self.port_name, baudrate=self.baudrate, bytesize=serial.EIGHTBITS,
                                             timeout=0, **({"exclusive": True} if device else {}))
        except serial.SerialException as exc:
            if newly_locked:
                self.lock.release()
            if device and "exclusively lock" in str(exc):
                raise busy_error(self.port_name, None) from None
            raise
        except BaseException:
            if newly_locked:
                self.lock.release()
            raise
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    def closePort(self):  # noqa: N802
        try:
            if self.ser is not None:
                self.ser.close()
        finally:
            self.is_open = False
            if self.exclusive:
                self.lock.release()

    def clearPort(self):  # noqa: N802
        return self._io("clearing the input buffer", self.ser.reset_input_buffer)

    def getBytesAvailable(self):  # noqa: N802
        return self._io("reading", lambda: self.ser.in_waiting)

    def readPort(self, length):  # noqa: N802
        return self._io("reading", lambda: self.ser.read(length))

    def writePort(self, packet):  # noqa: N802
        return self._io("writing", lambda: self.ser.write(packet))

    def isPacketTimeout(self):  # noqa: N802
        """The SDK's receive loops read, then ask whether the time is up: a process descheduled in between
        (a loaded host) would count a reply that has arrived meanwhile as lost. Bytes waiting are read first.

        A reply that is :data:`SPIN_S` late is waited for: the port watched until it is readable (or the packet
        timeout passes) instead of returning at once, as the SDK's loops would spin a core for as long as a servo
        takes to answer (a silent servo's timeout, a broadcast ping at 9600 bit/s: 4 s, a USB adapter's 16 ms
        latency timer). A prompt reply is still polled for (a wake-up costs ~0.05 ms on a virtual machine)."""
        if self.getBytesAvailable() > 0:
            return False
        waited_ms = self.getTimeSinceStart()
        if waited_ms > SPIN_S * 1000.0 and not super().isPacketTimeout():
            self._wait_readable((self.packet_timeout - waited_ms) / 1000.0)
            if self.getBytesAvailable() > 0:
                return False
        return super().isPacketTimeout()

    def _wait_readable(self, timeout_s: float) -> None:
        """Block until the port has bytes or ``timeout_s`` passed. A port without a file descriptor
        (``socket://``, ``rfc2217://``, ``robokinsim://``) is polled every :data:`POLL_S` instead."""
        if timeout_s <= 0:
            return
        try:
            fd = self.ser.fileno()
        except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
            time.sleep(min(timeout_s, POLL_S))
            return
        with contextlib.suppress(OSError, ValueError):
            select.select([fd], [], [], timeout_s)
