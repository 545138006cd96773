"""Where the monitor's telemetry comes from: a ``.tlog`` replay or a live UDP stream.

Each runner feeds a :class:`~uav_fdi.mavlink.monitor.TelemetryMonitor` and returns its result.

Example
-------
>>> open_source("udpin:127.0.0.1:14550")
('udpin', '127.0.0.1', 14550)
"""

from __future__ import annotations

import select
import socket
import time
from pathlib import Path

from uav_fdi.errors import UserInputError
from uav_fdi.mavlink.link import parse_endpoint

__all__ = ["open_source", "run_tlog", "run_udp"]


def open_source(spec: str, where: str = "--telemetry"):
    """``("tlog", path)`` for an existing file, ``("udpin", host, port)`` for ``udpin:HOST:PORT``.

    Parameters
    ----------
    spec : str
        A ``.tlog`` path or ``udpin:HOST:PORT``.
    where : str
        The option it came from, for the error message.
    """
    spec = str(spec)
    if spec.startswith("udpin:"):
        host, port = parse_endpoint(spec, "udpin", where)
        return "udpin", host, port
    p = Path(spec)
    if not p.is_file():
        raise UserInputError(f"{where}: {spec!r} is neither an existing .tlog file nor udpin:HOST:PORT; "
                             "give a telemetry log or a UDP address to listen on")
    return "tlog", p


def run_tlog(monitor, path) -> dict:
    """Replay a ``.tlog`` through the monitor; returns its result.

    Parameters
    ----------
    monitor : TelemetryMonitor
        The monitor to feed.
    path : str or Path
        The ``.tlog`` file.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise UserInputError(f"--telemetry: cannot read {path} ({exc.strerror})") from None
    monitor.feed_tlog(data)
    return monitor.finish()


def run_udp(monitor, host: str, port: int, timeout_s: float = 10.0, wait_s: float = 60.0,
            duration_s=None) -> dict:
    """Listen on ``host:port``: up to ``wait_s`` for the first datagram, then until none came for ``timeout_s``
    (or ``duration_s`` passed, or Ctrl-C).

    Parameters
    ----------
    monitor : TelemetryMonitor
        The monitor to feed.
    host : str
        Host to listen on.
    port : int
        Port to listen on.
    timeout_s : float
        Stop after this long without a datagram, s.
    wait_s : float
        How long to wait for the first datagram, s.
    duration_s : float, optional
        Stop after this long in all, s.
    """
    try:
        info = socket.getaddrinfo(host, port, socket.AF_UNSPEC, socket.SOCK_DGRAM)[0]
        sock = socket.socket(info[0], socket.SOCK_DGRAM)
        sock.bind(info[4])
    except OSError as exc:
        raise UserInputError(f"--telemetry: cannot listen on {host}:{port} ({exc.strerror or exc}); "
                             "choose another port") from None
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)  # bursts (the kernel caps it)
    except OSError:
        pass
    t0 = time.monotonic()
    last = None
    try:
        while True:
            now = time.monotonic()
            if (now - last > timeout_s if last is not None else now - t0 > wait_s) or \
                    (duration_s is not None and now - t0 > duration_s):
                break
            ready, _, _ = select.select([sock], [], [], 0.2)
            if not ready:
                continue
            data = sock.recv(65535)
            last = time.monotonic()
            monitor.feed_datagram(data, time.time())
    except KeyboardInterrupt:
        monitor.warnings.info(monitor.t_now, "interrupted: finishing")
    finally:
        sock.close()
    return monitor.finish()
