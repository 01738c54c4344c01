"""``python -I -S warm_start_client.py ARGS...``: ``python ARGS...``, run by a warm starter if one fits.

The test suite's stand-in for a fresh ``python`` process (tests/warm_start.py says why). It
hands its argument list, folder, environment and standard streams to the starter named by
``$SINGLETRACK_TEST_WARM_START``, forwards the signals it gets, and exits as the program did.
Where no starter answers, the arguments are not the forms it can run (``-m MOD``, ``-c CODE``,
``SCRIPT``), or the starter was started with another environment for the interpreter, it
becomes the plain ``python ARGS...`` (``exec``), so what runs is always what ``python`` would run.
Standard library only, for a start of a few milliseconds.
"""

import json
import os
import signal
import socket
import struct
import sys

ADDRESS_VARIABLE = "SINGLETRACK_TEST_WARM_START"
FORWARDED_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1, signal.SIGUSR2)


def runs_as_python(args: list[str]) -> bool:
    """The argument forms the starter runs exactly as ``python`` does; anything else goes to ``python``."""
    if len(args) >= 2 and args[0] in ("-m", "-c"):
        return True
    return bool(args) and not args[0].startswith("-") and os.path.isfile(args[0])


def plain_python(args: list[str]) -> None:
    os.execv(sys.executable, [sys.executable, *args])


def receive_exactly(conn: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = conn.recv(n - len(data))
        if not chunk:
            raise ConnectionError("the warm starter closed the connection")
        data += chunk
    return data


def main(args: list[str]) -> None:
    address = os.environ.get(ADDRESS_VARIABLE)
    if not address or not runs_as_python(args):
        plain_python(args)
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        conn.connect(address)
    except OSError:
        conn.close()
        plain_python(args)
    request = json.dumps({"argv": args, "cwd": os.getcwd(), "env": dict(os.environ)}).encode()
    socket.send_fds(conn, [struct.pack("!I", len(request)) + request], [0, 1, 2])

    def forward(sig: int, _frame: object) -> None:
        try:
            conn.sendall(struct.pack("!i", sig))
        except OSError:
            pass

    for number in FORWARDED_SIGNALS:
        signal.signal(number, forward)
    answer = receive_exactly(conn, 1)
    if answer == b"P":
        conn.close()
        plain_python(args)
    (status,) = struct.unpack("!i", receive_exactly(conn, 4))
    if status < 0:
        signal.signal(-status, signal.SIG_DFL)
        os.kill(os.getpid(), -status)
        os._exit(128 - status)
    os._exit(status)


if __name__ == "__main__":
    main(sys.argv[1:])
