"""``--web [HOST:]PORT``: the address the live view listens on (no imports beyond the standard
library: the command line parses it for every run)."""

from __future__ import annotations

import ipaddress

DEFAULT_HOST = "127.0.0.1"  # loopback: this machine only, unless the user names another address
DEFAULT_PORT = 8080


def parse_address(text: str) -> tuple[str, int]:
    """``PORT``, ``HOST:PORT``, ``:PORT`` or ``[IPv6]:PORT`` -> (host, port); the host defaults to loopback.
    ValueError saying the form."""
    text = text.strip()
    host, sep, port_s = text.rpartition(":")
    if not sep:
        host, port_s = "", text
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    elif ":" in host:
        raise ValueError(f"{text!r}: write an IPv6 host in brackets, e.g. [::1]:{DEFAULT_PORT}")
    if not port_s.isdigit() or not 0 <= int(port_s) <= 65535:
        raise ValueError(f"{text!r}: must be [HOST:]PORT with PORT 0-65535 (0: any free port), "
                         f"e.g. {DEFAULT_PORT} or 0.0.0.0:{DEFAULT_PORT}")
    return host or DEFAULT_HOST, int(port_s)


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def hostport(host: str, port: int) -> str:
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


