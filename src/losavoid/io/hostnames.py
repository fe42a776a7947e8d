"""Host names in URLs, checked before any resolver sees them (one line, never a traceback).

``socket.getaddrinfo`` raises ``UnicodeError`` (not ``OSError``) for a label longer than 63
characters or an empty one (``a..b``): every URL's host goes through :func:`host_problem`.
"""

from __future__ import annotations

import ipaddress

MAX_NAME = 253  # characters of a DNS name
MAX_LABEL = 63


def host_problem(host: str) -> str:
    """Why ``host`` cannot be a host name or an IP address ('' if it can)."""
    if not host:
        return "empty host"
    try:
        ipaddress.ip_address(host)
        return ""
    except ValueError:
        pass
    shown = host if len(host) <= 40 else host[:37] + "..."
    if len(host) > MAX_NAME:
        return f"host {shown!r}: longer than {MAX_NAME} characters"
    try:
        ascii_name = host.encode("idna").decode("ascii")
    except UnicodeError:
        return f"host {shown!r}: not a valid host name (empty label or one over 63 characters)"
    for label in ascii_name.rstrip(".").split("."):
        if not label or len(label) > MAX_LABEL:
            return f"host {shown!r}: not a valid host name (empty label or one over 63 characters)"
        if label.startswith("-") or label.endswith("-"):
            return f"host {shown!r}: a label may not start or end with '-'"
    return ""
