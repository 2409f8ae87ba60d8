"""Arms across machines on Eclipse Zenoh: ``robokin serve`` an arm, drive it from anywhere with
:func:`connect`, stream one arm's joints to another (``robokin follow``). Needs ``eclipse-zenoh``
(``pip install robokin[zenoh]``)."""

from robokin.remote.client import RemoteArm, connect
from robokin.remote.protocol import ArmGoneError, BusyError, NotServedError, RefusedError, RemoteError

__all__ = ["ArmGoneError", "BusyError", "NotServedError", "RefusedError", "RemoteArm", "RemoteError", "connect"]
