"""Link strings (docs/design.md) parsed into small typed specs, before anything is opened.

The grammar follows MAVProxy/pymavlink so MAVLink users feel at home:

==============================  ==============================================================
``udpin:HOST:PORT``             bind HOST:PORT and receive; ``udpin:PORT`` binds loopback
                                (127.0.0.1); ``udpin::PORT`` or ``udpin:0.0.0.0:PORT`` binds
                                every interface. ``udp:`` is an alias (as in pymavlink).
``udpout:HOST:PORT``            send to HOST:PORT (and read replies)
``tcp:HOST:PORT``               TCP client (reconnects)
``tcpin:HOST:PORT``             TCP server; ``tcpin:PORT`` loopback, ``tcpin::PORT`` all
``/dev/ttyUSB0[,BAUD]``         a serial device (pyserial), default 9600 baud; also
                                ``COM3[,BAUD]`` and any existing character device;
                                ``,auto`` finds the rate the data decode at (4800-115200)
``pty[,BAUD]``                  a new virtual serial pair; its far end's path is printed by
                                the caller; with a baud, writes are paced to it
``SCHEME://...``                a pyserial URL: ``socket://``, ``loop://``, ``rfc2217://``,
                                ``spy://``, ``alt://``, ``hwgrep://``, ``cp2110://``
``mqtt://[USER@]HOST[:PORT]/T`` an MQTT broker (``mqtts://``: TLS, default port 8883; plain
                                1883); ``T`` a topic filter (``chutewind/+/+/fix``) or a
                                prefix (:class:`MqttSpec`)
anything else                   a file path (a recorded stream as a source, written as a sink)
==============================  ==============================================================

IPv6 addresses go in brackets: ``udpin:[::1]:14550``. Port 0 (``udpin:0``) on a listener picks
a free port (see the link's ``local_address``). Nonsense raises :class:`LinkError` naming
what is wrong; nothing is opened by :func:`parse_link`.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path

from protocol.errors import LinkError

#: Default serial speed for devices (docs/design.md: ``/dev/ttyUSB0,9600``) and for a paced pty.
DEFAULT_BAUD = 9600
#: The serial speeds a link string (``,BAUD``) or a caller's baud option may name.
BAUD_MIN = 50
BAUD_MAX = 10_000_000

#: URL schemes pyserial 3.5 ships handlers for (serial/urlhandler/protocol_*.py).
PYSERIAL_SCHEMES = ("socket", "loop", "rfc2217", "spy", "alt", "hwgrep", "cp2110")

LOOPBACK = "127.0.0.1"
ALL_INTERFACES = "0.0.0.0"

_URL_RE = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*)://")
_BAUD_RE = re.compile(r"^(.*),\s*(\d+|auto)\s*$", re.IGNORECASE)
_COM_RE = re.compile(r"^COM\d+$", re.IGNORECASE)


@dataclass(frozen=True, slots=True)
class SerialSpec:
    """A serial device path (``/dev/ttyUSB0``); ``baud`` None means "not given";
    ``auto_baud``: ``,auto`` was given (find the rate, :mod:`protocol.links.serialport`)."""

    device: str
    baud: int | None = None
    auto_baud: bool = False


@dataclass(frozen=True, slots=True)
class PtySpec:
    """A new pseudo-terminal pair; ``baud`` None means "not given" (unpaced)."""

    baud: int | None = None


@dataclass(frozen=True, slots=True)
class UrlSpec:
    """A pyserial URL (``socket://localhost:7000``, ``loop://``...)."""

    url: str
    scheme: str


@dataclass(frozen=True, slots=True)
class UdpSpec:
    """``udpin`` (``mode="in"``: bind and receive) or ``udpout`` (``"out"``: send to)."""

    mode: str
    host: str
    port: int


@dataclass(frozen=True, slots=True)
class TcpSpec:
    """``tcp`` (``mode="client"``) or ``tcpin`` (``mode="server"``)."""

    mode: str
    host: str
    port: int


@dataclass(frozen=True, slots=True)
class FileSpec:
    """A file path: a recorded stream to read, or a file to write the stream to."""

    path: Path


#: MQTT ports of the IANA registry: plain and over TLS.
MQTT_PORT = 1883
MQTTS_PORT = 8883
#: The topic prefix of the station network when a URL names none.
DEFAULT_MQTT_PREFIX = "chutewind"


@dataclass(frozen=True, slots=True)
class MqttSpec:
    """An MQTT broker and a topic path: ``mqtt://[USER@]HOST[:PORT][/PATH]``.

    ``tls`` for ``mqtts://``; ``username`` from the URL's user part (the password is never
    in a URL: callers take it from a file or the environment); ``path`` is what follows the
    host, without its leading ``/`` ("" when absent). As a *prefix* (``--publish``,
    ``--broker``) the path must hold no wildcard; as a *source* it is a topic filter, and a
    path without wildcards means every station's fixes under that prefix
    (:attr:`topic_filter`).
    """

    host: str
    port: int
    tls: bool = False
    path: str = ""
    username: str | None = None

    @property
    def prefix(self) -> str:
        """The topic prefix (``chutewind`` when the URL names none)."""
        return self.path or DEFAULT_MQTT_PREFIX

    @property
    def topic_filter(self) -> str:
        """The subscription of a source: the path if it has a wildcard, else every station's
        and sonde's ``fix`` under it."""
        if "+" in self.path or "#" in self.path:
            return self.path
        return f"{self.prefix}/+/+/fix"

    @property
    def url(self) -> str:
        """The URL back (without a user part)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        path = f"/{self.path}" if self.path else ""
        return f"{'mqtts' if self.tls else 'mqtt'}://{host}:{self.port}{path}"


LinkSpec = SerialSpec | PtySpec | UrlSpec | UdpSpec | TcpSpec | FileSpec | MqttSpec

_NET_PREFIXES = {
    "udpin": ("udp", "in"),
    "udp": ("udp", "in"),
    "udpout": ("udp", "out"),
    "tcp": ("tcp", "client"),
    "tcpin": ("tcp", "server"),
}


def _parse_baud(text: str, spec: str) -> int:
    baud = int(text)
    if not BAUD_MIN <= baud <= BAUD_MAX:
        raise LinkError(f"link {spec!r}: baud must be {BAUD_MIN}-{BAUD_MAX}, got {baud}", spec)
    return baud


def _parse_port(text: str, spec: str, *, allow_zero: bool) -> int:
    if not text.isdigit():
        raise LinkError(f"link {spec!r}: port must be a number 1-65535, got {text!r}", spec)
    port = int(text)
    low = 0 if allow_zero else 1
    if not low <= port <= 65535:
        what = "0-65535 (0: any free port)" if allow_zero else "1-65535"
        raise LinkError(f"link {spec!r}: port must be {what}, got {port}", spec)
    return port


def _split_host_port(rest: str, spec: str, *, listener: bool) -> tuple[str, int]:
    """``HOST:PORT``, ``[V6]:PORT``, ``:PORT`` (listener: all interfaces), ``PORT``
    (listener: loopback)."""
    if rest.startswith("["):
        end = rest.find("]")
        if end < 0 or rest[end + 1 : end + 2] != ":":
            raise LinkError(f"link {spec!r}: expected [IPV6]:PORT", spec)
        host, port_text = rest[1:end], rest[end + 2 :]
    elif ":" in rest:
        host, _, port_text = rest.rpartition(":")
        if ":" in host:
            raise LinkError(f"link {spec!r}: put IPv6 addresses in brackets: [::1]:PORT", spec)
        if host == "":
            if not listener:
                raise LinkError(f"link {spec!r}: a host is needed (HOST:PORT)", spec)
            host = ALL_INTERFACES
    else:
        if not listener:
            raise LinkError(f"link {spec!r}: expected HOST:PORT", spec)
        host, port_text = LOOPBACK, rest
    if not host:
        raise LinkError(f"link {spec!r}: empty host", spec)
    return host, _parse_port(port_text, spec, allow_zero=listener)


def _check_topic(path: str, spec: str) -> None:
    """An MQTT topic filter's grammar (MQTT 3.1.1 section 4.7): levels split by ``/``, ``+``
    alone in its level, ``#`` alone and last; no empty level, no NUL."""
    levels = path.split("/")
    for i, level in enumerate(levels):
        if level == "":
            raise LinkError(f"link {spec!r}: empty topic level in {path!r}", spec)
        if "\0" in level or ("+" in level and level != "+") \
                or ("#" in level and (level != "#" or i != len(levels) - 1)):
            raise LinkError(f"link {spec!r}: bad topic filter {path!r} ('+' and '#' stand "
                            "alone in a level, '#' only last)", spec)


def parse_mqtt(spec: str) -> MqttSpec:
    """Parse ``mqtt://[USER@]HOST[:PORT][/PATH]`` (``mqtts://`` for TLS). LinkError names
    what is wrong: another scheme, a password in the URL, a bad port or topic."""
    text = spec.strip()
    scheme, sep, rest = text.partition("://")
    scheme = scheme.lower()
    if not sep or scheme not in ("mqtt", "mqtts"):
        raise LinkError(f"link {spec!r}: expected mqtt://HOST[:PORT][/PREFIX] or mqtts://...",
                        spec)
    authority, _, path = rest.partition("/")
    user = None
    if "@" in authority:
        user, _, authority = authority.rpartition("@")
        if ":" in user:
            raise LinkError(f"link {spec!r}: no password in the URL (give it in a file or "
                            "an environment variable)", spec)
        if not user:
            raise LinkError(f"link {spec!r}: empty user name before '@'", spec)
    tls = scheme == "mqtts"
    default_port = MQTTS_PORT if tls else MQTT_PORT
    if authority.startswith("[") or authority.count(":") == 1:
        host, port = _split_host_port(authority, spec, listener=False)
    elif ":" in authority:
        raise LinkError(f"link {spec!r}: put IPv6 addresses in brackets: [::1]:PORT", spec)
    else:
        host, port = authority, default_port
    if not host:
        raise LinkError(f"link {spec!r}: a broker host is needed (mqtt://HOST[:PORT])", spec)
    path = path.strip("/")
    if path:
        _check_topic(path, spec)
    return MqttSpec(host, port, tls, path, user)


def _is_serial_device(path: str) -> bool:
    if path.startswith("/dev/") or _COM_RE.match(path):
        return True
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False


def parse_link(spec: str) -> LinkSpec:
    """Parse a link string into its typed spec (see the module docstring for the grammar).

    Raises :class:`LinkError` with a message naming the problem for anything malformed:
    empty strings, unknown URL schemes, bad ports or bauds, missing hosts.
    """
    if not isinstance(spec, str):
        raise LinkError(f"a link string must be a str, got {type(spec).__name__}", spec)
    text = spec.strip()
    if not text:
        raise LinkError("empty link string (expected e.g. udpin:14550, pty, /dev/ttyUSB0,9600)")

    m = _URL_RE.match(text)
    if m:
        scheme = m.group(1).lower()
        if scheme in ("mqtt", "mqtts"):
            return parse_mqtt(text)
        if scheme not in PYSERIAL_SCHEMES:
            raise LinkError(
                f"link {spec!r}: unknown URL scheme {scheme}:// "
                f"(pyserial knows {', '.join(s + '://' for s in PYSERIAL_SCHEMES)}; "
                "for networks use udpin:/udpout:/tcp:/tcpin:, mqtt://)",
                spec,
            )
        return UrlSpec(text, scheme)

    head, sep, rest = text.partition(":")
    if sep and head.lower() in _NET_PREFIXES:
        proto, mode = _NET_PREFIXES[head.lower()]
        host, port = _split_host_port(rest.strip(), spec, listener=mode in ("in", "server"))
        if proto == "udp":
            return UdpSpec(mode, host, port)
        return TcpSpec(mode, host, port)

    baud: int | None = None
    auto = False
    body = text
    bm = _BAUD_RE.match(text)
    if bm:
        body = bm.group(1).strip()
        if bm.group(2).lower() == "auto":
            auto = True
        else:
            baud = _parse_baud(bm.group(2), spec)
    elif "," in text and (text.split(",")[0].strip().lower() == "pty"
                          or _is_serial_device(text.split(",")[0].strip())):
        raise LinkError(f"link {spec!r}: baud after ',' must be a number, e.g. ,9600", spec)

    if body.lower() == "pty":
        if auto:
            raise LinkError(f"link {spec!r}: a pty has no baud rate to find; give one "
                            "(pty,9600) or none", spec)
        return PtySpec(baud)
    if _is_serial_device(body):
        return SerialSpec(body, baud, auto)
    if baud is not None or auto:
        raise LinkError(
            f"link {spec!r}: ',BAUD' only applies to serial devices and pty; "
            f"{body!r} is not a device",
            spec,
        )
    if sep and head.lower() in ("udpbcast", "udpbroadcast", "serial", "file", "tcpout"):
        raise LinkError(f"link {spec!r}: {head}: links are not supported", spec)
    return FileSpec(Path(body))
