"""Network addresses: is a host this machine's loopback (the panel and the Zenoh server bind there by default,
and need a token or TLS anywhere else)?"""

from __future__ import annotations

import ipaddress


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
