"""Shared by the server tests: a server in a thread on a free loopback port, and a client socket."""

from __future__ import annotations

import socket
import threading
import time
from contextlib import contextmanager

from singletrack.realtime.server import Server, ServerConfig

#: ``serve`` options for a drive's server child whose ticks nothing times: its 1 kHz clock
#: sleeps to each deadline instead of spinning the last 300 us (a third of a core for as long
#: as the drive runs).
SLEEP_ONLY = ["--spin-us", "0"]


@contextmanager
def server_thread(**kw):
    """An external-clock (unless told otherwise) server on a free 127.0.0.1 port, in a thread;
    stopped, joined and closed at the end."""
    kw.setdefault("clock", "external")
    srv = Server(ServerConfig(listen=("127.0.0.1", 0), status=False, **kw))
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    try:
        yield srv
    finally:
        srv.stop()
        th.join(10)
        srv.close()
        assert not th.is_alive()


def client_socket(timeout: float = 2.0) -> socket.socket:
    """A UDP socket bound to a free 127.0.0.1 port."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(timeout)
    return s


def wait_until(pred, timeout_s: float = 15.0, what: str = "condition", poll_s: float = 0.01) -> None:
    """Wait for ``pred()`` to hold (a hang guard, not a timing check); fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


class Receiver:
    """Every datagram sent to a 127.0.0.1 port until stopped (read in a thread)."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.address = self.sock.getsockname()
        self.datagrams: list[bytes] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            try:
                self.datagrams.append(self.sock.recv(2048))
            except TimeoutError:
                continue

    def stop(self):
        self._stop.set()
        self._thread.join(5)
        self.sock.close()
