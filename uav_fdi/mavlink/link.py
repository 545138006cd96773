"""MAVLink plumbing shared by the streams: dialect, UDP output that never blocks, encoders.

Messages are MAVLink 2 frames of pymavlink's ``ardupilotmega`` dialect (it
includes ``common``, and adds ``AOA_SSA``).  An output is given as
``udpout:HOST:PORT`` (datagrams to a ground station listening there, e.g.
MAVProxy ``--master=udpin:HOST:PORT``) or ``none`` (no network: only the
``.tlog`` is written).

Sending never blocks and never raises into a flight: the socket is
non-blocking and connected, so Linux reports an unreachable port
(ECONNREFUSED) on a later send; every send the operating system refuses is
counted as dropped, by reason.

Example
-------
>>> ch = Channel(sysid=1, compid=191)
>>> ch.send(ch.mav.heartbeat_encode(18, 8, 0, 0, 4), t=0.0)
>>> ch.report()["sent"]
{'HEARTBEAT': 1}
"""

from __future__ import annotations

import errno
import math
import socket
from collections import Counter

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from uav_fdi.errors import UserInputError

__all__ = ["mavlink2", "parse_endpoint", "UdpOutput", "open_output", "Channel", "Every", "check_rate",
           "time_boot_ms", "time_usec"]


def parse_endpoint(spec: str, scheme: str, where: str) -> tuple[str, int]:
    """``(host, port)`` of ``SCHEME:HOST:PORT``; UserInputError naming ``where`` otherwise.

    Parameters
    ----------
    spec : str
        The endpoint, ``SCHEME:HOST:PORT``.
    scheme : str
        The scheme it must have, e.g. ``"udpout"``.
    where : str
        The option it came from, for the error message.
    """
    parts = str(spec).split(":")
    if len(parts) != 3 or parts[0] != scheme or not parts[1]:
        raise UserInputError(f"{where}: expected {scheme}:HOST:PORT (e.g. {scheme}:127.0.0.1:14550), got {spec!r}")
    try:
        port = int(parts[2])
    except ValueError:
        port = -1
    if not 0 < port < 65536:
        raise UserInputError(f"{where}: port must be an integer 1..65535, got {parts[2]!r}")
    return parts[1], port


class UdpOutput:
    """Datagrams to ``host:port`` from a non-blocking connected socket; refused sends are counted.

    Parameters
    ----------
    host : str
        Destination host.
    port : int
        Destination port.
    where : str
        The option it came from, for the error messages.
    """

    def __init__(self, host: str, port: int, where: str = "--mavlink"):
        try:
            info = socket.getaddrinfo(host, port, socket.AF_UNSPEC, socket.SOCK_DGRAM)[0]
        except socket.gaierror as exc:
            raise UserInputError(f"{where}: cannot resolve host {host!r} ({exc.strerror}); give an IP address") \
                from None
        self.spec = f"udpout:{host}:{port}"
        self.sock = socket.socket(info[0], socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        try:
            self.sock.connect(info[4])
        except OSError as exc:
            self.sock.close()
            raise UserInputError(f"{where}: cannot send to {host}:{port} ({exc.strerror}); check the address") \
                from None
        self.sent = 0
        self.dropped = 0
        self.errors: Counter = Counter()

    def send(self, buf: bytes) -> bool:
        """Send one datagram; False (and counted) if the operating system refused it."""
        try:
            self.sock.send(buf)
        except OSError as exc:  # EAGAIN (buffer full), ECONNREFUSED (nobody listens), EHOSTUNREACH, ...
            self.dropped += 1
            self.errors[errno.errorcode.get(exc.errno, str(exc.errno))] += 1
            return False
        self.sent += 1
        return True

    def close(self) -> None:
        self.sock.close()

    def report(self) -> dict:
        return {"output": self.spec, "datagrams_sent": self.sent, "datagrams_dropped": self.dropped,
                "drop_reasons": dict(self.errors)}


def open_output(spec, where: str = "--mavlink"):
    """:class:`UdpOutput` for ``udpout:HOST:PORT``; None for ``none`` or None.

    Parameters
    ----------
    spec : str or None
        ``udpout:HOST:PORT``, ``none`` or None.
    where : str
        The option it came from, for the error message.
    """
    if spec is None or spec == "none":
        return None
    host, port = parse_endpoint(spec, "udpout", where)
    return UdpOutput(host, port, where)


class Channel:
    """One MAVLink component: an encoder (system and component id) writing to an output and a ``.tlog``.

    ``send(msg, t)`` packs ``msg`` (sequence numbers advance per component),
    appends it to the ``.tlog`` writer with the simulated time ``t`` and sends it
    to the output.  Counts per message type (``sent``) are of messages produced;
    the output counts what the network refused.

    Parameters
    ----------
    sysid : int
        MAVLink system id.
    compid : int
        MAVLink component id.
    output : UdpOutput, optional
        Where the messages are sent; None: nowhere.
    tlog : TlogWriter, optional
        The ``.tlog`` writer the messages are appended to; None: no file.
    """

    def __init__(self, sysid: int = 1, compid: int = 1, output: UdpOutput | None = None, tlog=None):
        self.mav = mavlink2.MAVLink(self, srcSystem=int(sysid), srcComponent=int(compid))
        self.output = output
        self.tlog = tlog
        self.counts: Counter = Counter()
        self._t = 0.0

    def write(self, buf: bytes) -> None:  # called by pymavlink's MAVLink.send
        if self.tlog is not None:
            self.tlog.write(self._t, buf)
        if self.output is not None:
            self.output.send(buf)

    def send(self, msg, t: float) -> None:
        self._t = float(t)
        self.mav.send(msg)
        self.counts[msg.get_type()] += 1

    def close(self) -> None:
        if self.tlog is not None:
            self.tlog.close()

    def report(self) -> dict:
        out = {"sysid": self.mav.srcSystem, "compid": self.mav.srcComponent, "sent": dict(self.counts),
               "messages": sum(self.counts.values())}
        if self.output is not None:
            out.update(self.output.report())
        if self.tlog is not None:
            out["tlog_records"] = self.tlog.records
        return out


def time_boot_ms(t: float) -> int:
    """Simulated time as a MAVLink ``time_boot_ms`` (uint32, ms since the flight started).

    Parameters
    ----------
    t : float
        Simulated time, s.
    """
    return int(round(t * 1e3)) % (1 << 32)


def time_usec(t: float) -> int:
    """Simulated time as a MAVLink ``time_usec`` (us since the flight started).

    Parameters
    ----------
    t : float
        Simulated time, s.
    """
    return int(round(t * 1e6))


#: Slowest stream rate accepted, Hz.
MIN_RATE_HZ = 0.01


def check_rate(rate_hz, where: str, loop_rate_hz: float | None = None) -> float:
    """A positive, finite rate, at most the loop rate; UserInputError naming ``where`` otherwise.

    Parameters
    ----------
    rate_hz : float
        The rate, Hz.
    where : str
        The option it came from, for the error message.
    loop_rate_hz : float, optional
        The flight loop's rate, the upper bound.
    """
    try:
        r = float(rate_hz)
    except (TypeError, ValueError):
        r = math.nan
    if not (math.isfinite(r) and r > 0):
        raise UserInputError(f"{where}: expected a positive rate in Hz, got {rate_hz!r}")
    if r < MIN_RATE_HZ:
        raise UserInputError(f"{where}: {r:g} Hz is below the {MIN_RATE_HZ:g} Hz allowed (one message every "
                             f"{1 / MIN_RATE_HZ:g} s); give a rate of at least {MIN_RATE_HZ:g} Hz")
    if loop_rate_hz is not None and r > loop_rate_hz * (1 + 1e-9):
        raise UserInputError(f"{where}: {r:g} Hz is above the flight's loop rate {loop_rate_hz:g} Hz; "
                             f"choose at most {loop_rate_hz:g}")
    return r


class Every:
    """Simulated-time schedule at ``rate_hz``: ``due(t)`` is True once per period, on the grid ``n / rate_hz``.

    >>> e = Every(10.0)
    >>> sum(e.due(k * 0.01) for k in range(100))
    10

    Parameters
    ----------
    rate_hz : float
        The rate, Hz.
    """

    def __init__(self, rate_hz: float):
        self.rate = float(rate_hz)
        self._next = None

    def due(self, t: float) -> bool:
        x = t * self.rate
        if self._next is not None and self._next - 2.0 <= x < self._next - 1e-6:  # earlier: time went back
            return False
        self._next = math.floor(t * self.rate + 1e-6) + 1
        return True
