"""What the operating system says about a serial port: which tty it is, what kind of adapter, its latency timer
and who may open it. Pure reads of files under ``/dev`` and ``/sys``; nothing here talks to a servo.

A USB serial adapter with an FTDI chip (U2D2, USB2Dynamixel, most FT232 dongles) holds received bytes for up to
its *latency timer* before it hands them to the host: 16 ms by default on Linux, which caps a control loop
that reads back every cycle near ``1000 / (2 · 16) ≈ 31 Hz``. The timer lives in
``/sys/bus/usb-serial/devices/<tty>/latency_timer`` (milliseconds), where ``<tty>`` is the basename of the
port's real path (``/dev/serial/by-id/usb-FTDI…`` → ``ttyUSB0``). ``sysfs_root`` lets tests point the reads at
a fake tree.
"""

from __future__ import annotations

import grp
import os
import pwd
import stat
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

SYSFS_ROOT = "/sys"
"""Where sysfs is mounted (functions take ``sysfs_root=None`` to mean this)."""

LATENCY_OK_MS = 2
"""A latency timer above this (ms) is worth fixing for a streaming arm."""

UDEV_RULE_FILE = "/etc/udev/rules.d/99-robokin-ftdi.rules"
UDEV_RULE = 'ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{latency_timer}="1"'
"""A udev rule that sets every FTDI adapter's latency timer to 1 ms when it is plugged in."""


class PortKind(str, Enum):
    """What a port is, as far as the OS tells."""

    URL = "url"                 # a pyserial URL (robokinsim://, socket://, rfc2217://): no device
    PTY = "pty"                 # a pseudo-terminal (robokin sim-bus, socat)
    USB_SERIAL = "usb-serial"   # a USB serial converter (ftdi_sio, cp210x, ch341, …): /sys/bus/usb-serial
    USB_ACM = "usb-acm"         # a USB CDC-ACM device (ttyACM*: OpenRB-150, OpenCR, Arduino)
    SERIAL = "serial"           # any other tty (ttyS*, ttyAMA*)
    OTHER = "other"             # exists, but is not a character device


def is_url(port: str) -> bool:
    """Is ``port`` a pyserial URL rather than a device path?"""
    return "://" in port


def resolve_tty(port: str) -> str | None:
    """The kernel's name of the tty behind ``port`` (basename of its real path), or None for a URL."""
    if is_url(port):
        return None
    return os.path.basename(os.path.realpath(port))


def latency_timer_path(tty: str, sysfs_root: str | os.PathLike | None = None) -> Path:
    """Where the latency timer of USB serial tty ``tty`` lives (whether or not the file exists)."""
    return Path(sysfs_root or SYSFS_ROOT) / "bus" / "usb-serial" / "devices" / tty / "latency_timer"


def read_latency_timer_ms(port: str, sysfs_root: str | os.PathLike | None = None) -> int | None:
    """The latency timer (ms) of the USB adapter behind ``port``; None where there is none (a pty, a URL, a
    non-FTDI adapter, an unreadable or malformed file)."""
    tty = resolve_tty(port)
    if not tty:
        return None
    try:
        return int(latency_timer_path(tty, sysfs_root).read_text().strip())
    except (OSError, ValueError):
        return None


def latency_fix(tty: str) -> str:
    """The commands that set ``tty``'s latency timer to 1 ms now, and on every plug-in."""
    return (f"echo 1 | sudo tee {latency_timer_path(tty, '/sys')}; to keep it: "
            f"echo '{UDEV_RULE}' | sudo tee {UDEV_RULE_FILE} && sudo udevadm control --reload-rules")


def read_back_cap_hz(latency_ms: int) -> float:
    """A rough ceiling on read-back cycles per second under a latency timer of ``latency_ms``: two timer
    periods a cycle, the rule of thumb behind the usual "16 ms → ~30 Hz" (an estimate, not a measurement)."""
    return 1000.0 / (2 * max(latency_ms, 1))


@dataclass(frozen=True)
class AdapterInfo:
    """The port as the OS sees it: ``tty`` (kernel name), ``kind``, the usb-serial ``driver`` (ftdi_sio, …)
    and ``latency_timer_ms`` (None where the adapter has none)."""

    port: str
    real_path: str | None
    tty: str | None
    kind: PortKind
    driver: str | None
    latency_timer_ms: int | None


def describe_adapter(port: str, sysfs_root: str | os.PathLike | None = None) -> AdapterInfo:
    """Classify ``port`` and read its latency timer. The port must exist unless it is a URL."""
    if is_url(port):
        return AdapterInfo(port, None, None, PortKind.URL, None, None)
    real = os.path.realpath(port)
    tty = os.path.basename(real)
    usb_dir = Path(sysfs_root or SYSFS_ROOT) / "bus" / "usb-serial" / "devices" / tty
    driver = None
    try:
        is_chr = stat.S_ISCHR(os.stat(real).st_mode)
    except OSError:
        is_chr = False
    if usb_dir.exists():
        kind = PortKind.USB_SERIAL
        drv = usb_dir / "driver"
        driver = os.path.basename(os.path.realpath(drv)) if drv.exists() else None
    elif real.startswith("/dev/pts/") or tty.startswith("pty"):
        kind = PortKind.PTY
        tty = real.removeprefix("/dev/")
    elif tty.startswith("ttyACM"):
        kind = PortKind.USB_ACM
    elif is_chr:
        kind = PortKind.SERIAL
    else:
        kind = PortKind.OTHER
    return AdapterInfo(port, real, tty, kind, driver, read_latency_timer_ms(port, sysfs_root))


@dataclass(frozen=True)
class PortAccess:
    """Who may open a device: ``can_open`` (read and write, for this process), the device's ``group`` and
    ``mode``, whether this process has the group (``in_group``) and whether the user is listed in it in the
    group database but this login does not have it yet (``group_pending``: log in again)."""

    user: str
    can_open: bool
    group: str
    mode: str
    in_group: bool
    group_pending: bool


def port_access(path: str) -> PortAccess:
    """Read and write permission on device ``path`` (which must exist) for this process."""
    st = os.stat(path)
    uid = os.geteuid()
    try:
        user = pwd.getpwuid(uid).pw_name
    except KeyError:
        user = str(uid)
    try:
        group_entry = grp.getgrgid(st.st_gid)
        group, members = group_entry.gr_name, group_entry.gr_mem
    except KeyError:
        group, members = str(st.st_gid), []
    in_group = st.st_gid in os.getgroups() or st.st_gid == os.getegid()
    return PortAccess(user=user, can_open=os.access(path, os.R_OK | os.W_OK), group=group,
                      mode=stat.filemode(st.st_mode), in_group=in_group,
                      group_pending=not in_group and user in members)
