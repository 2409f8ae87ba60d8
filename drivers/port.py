"""The production serial port: dynamixel-sdk's PortHandler, opened through ``serial.serial_for_url``.

A plain device path (``/dev/ttyUSB0``, a ``robokin sim-bus`` link) opens exactly as the SDK's own class opens
it; a pyserial URL (``rfc2217://``, ``loop://``, or ``robokinsim://NAME`` once :mod:`drivers.sim.port` has
registered its handler) works under the unchanged packet handlers. Nothing here imports the simulator.
"""

from __future__ import annotations

import serial
from dynamixel_sdk import PortHandler


class URLPortHandler(PortHandler):
    """dynamixel-sdk's PortHandler, opening its port with ``serial.serial_for_url``."""

    def setupPort(self, cflag_baud):  # noqa: N802 - the SDK's name
        if self.is_open:
            self.closePort()
        self.ser = serial.serial_for_url(self.port_name, baudrate=self.baudrate, bytesize=serial.EIGHTBITS,
                                         timeout=0)
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True
