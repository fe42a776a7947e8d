"""One registry of the URLs losavoid opens beside a robot: links, pose sources, cameras.

Every URL a command takes (``--link``, ``--mocap``, ``--camera``, ``--ros2``) is opened
here: its scheme picks a :class:`Scheme` of that kind, and the scheme's opener gets the
parsed :class:`RobotURL` (one signature for every driver). ``losavoid schemes`` lists them all
with their help. A URL is split once, by :func:`split_url`: the scheme is lower-cased, the
query becomes ``options`` (a repeated key keeps its last value), a host is checked by
``losavoid.io.hostnames`` before any resolver sees it, and a port that is not a number in
0-65535 is refused. Errors are one line, of the kind's own exception class (``LinkError``,
``PoseSourceError``, ``CameraError``, ``Ros2UrlError``), naming the scheme and the part at
fault.

A lab adds its own driver in one file, either by calling :func:`register_scheme` before use
or through the entry-point group ``losavoid.schemes`` (each entry point names a module that
registers its schemes when imported)::

    from losavoid.io.urls import register_scheme

    def open_my_link(u):              # u: RobotURL
        return MyLink(u.host, u.port)

    register_scheme("link", "mylink", open_my_link, example="mylink://HOST:PORT",
                    help="our lab's radio bridge")
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from urllib.parse import parse_qsl, urlsplit

# kind -> (what a user passes it as, the module that registers the built-in schemes)
KINDS: dict[str, tuple[str, str]] = {
    "link": ("robot link (--link)", "losavoid.robot.links"),
    "pose": ("pose source (--mocap)", "losavoid.robot.mocap"),
    "camera": ("camera (--camera)", "losavoid.perception.source"),
    "ros2": ("ROS 2 graph (robot --ros2)", "losavoid.robot.ros2_settings"),
}
ENTRY_POINT_GROUP = "losavoid.schemes"
MAX_URL = 2048  # characters


@dataclass(frozen=True)
class RobotURL:
    """A URL split once: ``url`` as given, ``scheme`` (lower case), ``host`` ('' if none),
    ``port`` (None if none), ``netloc``, ``path`` and the query's ``options``."""

    url: str
    scheme: str
    host: str
    port: int | None
    netloc: str
    path: str
    options: dict[str, str]


@dataclass(frozen=True)
class Scheme:
    """One driver: its ``kind``, ``name`` (the URL scheme), ``opener(RobotURL, **context)``, an
    ``example`` URL and a one-line ``help``. ``check(RobotURL)``, when given, validates a URL
    without opening anything (a bad ``--link`` fails before the pose source opens)."""

    kind: str
    name: str
    opener: Callable[..., object]
    example: str
    help: str
    check: Callable[[RobotURL], None] | None = None


_SCHEMES: dict[str, dict[str, Scheme]] = {kind: {} for kind in KINDS}
_ERRORS: dict[str, type[Exception]] = {}
_loaded: set[str] = set()


def register_scheme(
    kind: str,
    name: str,
    opener: Callable[..., object],
    *,
    example: str,
    help: str,
    check: Callable[[RobotURL], None] | None = None,
) -> Scheme:
    """Register (or replace) the driver of ``name://`` URLs of ``kind``; returns it."""
    if kind not in KINDS:
        raise ValueError(f"kind: {kind!r} is not one of {', '.join(KINDS)}")
    name = name.lower()
    if not name.isascii() or not name[:1].isalpha() or not name.replace("+", "").isalnum():
        raise ValueError(f"scheme: {name!r} is not a URL scheme (a letter, then letters/digits)")
    scheme = Scheme(kind, name, opener, example, help, check)
    _SCHEMES[kind][name] = scheme
    return scheme


def set_error(kind: str, error: type[Exception]) -> None:
    """The exception class the ``kind``'s URLs fail with (its driver module sets it)."""
    _ERRORS[kind] = error


def _load(kind: str) -> None:
    if kind in _loaded:
        return
    _loaded.add(kind)
    importlib.import_module(KINDS[kind][1])
    if len(_loaded) == 1:  # a lab's own drivers, once
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            importlib.import_module(ep.value.split(":")[0])


def schemes(kind: str | None = None) -> list[Scheme]:
    """Every registered scheme (of ``kind``, or of all kinds in ``KINDS`` order)."""
    kinds = [kind] if kind is not None else list(KINDS)
    out: list[Scheme] = []
    for k in kinds:
        _load(k)
        out += _SCHEMES[k].values()
    return out


def error_of(kind: str) -> type[Exception]:
    _load(kind)
    return _ERRORS.get(kind, ValueError)


def split_url(kind: str, url: str) -> RobotURL:
    """Split ``url`` and find its scheme among ``kind``'s; the kind's error otherwise."""
    error = error_of(kind)
    known = _SCHEMES[kind]
    url = str(url)
    if len(url) > MAX_URL:
        raise error(f"{url[:40]!r}...: a URL of {len(url)} characters (at most {MAX_URL})")
    if not url.isprintable():
        raise error(f"{url[:60]!r}: a URL cannot hold control characters")
    try:
        parts = urlsplit(url)
    except ValueError as err:  # e.g. an unbalanced '[' in the host
        raise error(f"{url}: {err}") from None
    scheme = parts.scheme.lower()
    if scheme not in known:
        shown = scheme or "(none)"
        raise error(f"{url}: unknown scheme {shown} (known: {', '.join(known)})")
    try:
        host = parts.hostname or ""
    except ValueError as err:
        raise error(f"{scheme}: {err} in {url}") from None
    if host:
        from losavoid.io.hostnames import host_problem

        if why := host_problem(host):
            raise error(f"{scheme}: {why}")
    try:
        port = parts.port
    except ValueError:
        raise error(f"{scheme}: bad port in {url} (a number 0-65535)") from None
    options = dict(parse_qsl(parts.query, keep_blank_values=True))
    return RobotURL(url, scheme, host, port, parts.netloc, parts.path, options)


def check_url(kind: str, url: str) -> RobotURL:
    """Validate ``url`` as its driver would, without opening anything; returns it split."""
    u = split_url(kind, url)
    scheme = _SCHEMES[kind][u.scheme]
    if scheme.check is not None:
        scheme.check(u)
    return u


def open_url(kind: str, url: str, **context):
    """Open what ``url`` names with its scheme's driver: ``opener(RobotURL, **context)``.

    ``context``: what the calling command supplies beside the URL (a camera's clock, its
    frame rate and the image size the calibration expects); links and pose sources take none.
    """
    u = check_url(kind, url)
    return _SCHEMES[kind][u.scheme].opener(u, **context)


def unknown_options(u: RobotURL, known: tuple[str, ...], error: type[Exception]) -> None:
    """Refuse a query option the driver does not take (one line naming it)."""
    for key in u.options:
        if key not in known:
            shown = ", ".join(known) or "none"
            raise error(f"{u.scheme}: unknown option {key!r} (known: {shown})")


def listing() -> str:
    """Every scheme with its example and help, by kind: what ``losavoid schemes`` prints."""
    lines = []
    width = max(len(s.example) for s in schemes())
    for kind, (title, _) in KINDS.items():
        lines.append(f"{title}:")
        lines += [f"  {s.example:<{width}}  {s.help}" for s in schemes(kind)]
    return "\n".join(lines) + "\n"
