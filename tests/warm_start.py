"""A warm starter for the suite's ``python`` children: the program runs as in a fresh process,
without paying for the interpreter's and the model's start each time.

Most of the suite's child processes (the docs' blocks, the examples, the command line's own
exit-status tests) spend more time starting (the interpreter, ``import singletrack``, numba's
CPU target and the kernels' cache loads: 1.2 to 1.5 s of CPU) than running. The starter is a
Python process of its own that does all that once and then, per request, forks; the fork takes
on the caller's argument list, folder, environment and standard streams, and runs the program as
``python`` would (``-m MOD`` through runpy as ``-m`` does, ``-c CODE`` and ``SCRIPT`` in a fresh
``__main__``, with ``sys.argv`` and ``sys.path[0]`` as the interpreter sets them), to the
interpreter's own exit: exit status, tracebacks, ``atexit`` and the flush of the streams are the
interpreter's. The caller is tests/warm_start_client.py, which forwards its signals and exits as
the program did.

What cannot be the same is what the interpreter reads before a program starts: the starter is
started with the caller's environment for the interpreter (``PYTHON*``, ``SINGLETRACK_*``,
``NUMBA_*``, the locale, the home and cache folders, ...: ``interpreter_environment``), one
starter per such environment, and a request with another one runs as a plain ``python``.
Python's and numpy's global random generators are seeded afresh in each fork; the string hash
seed is the starter's; a traceback begins with two frames of the starter. The tests that check
a process's own start (the compile notice, the cache's recovery, a signal to a server, the FMU
host's exit, the command line's one-line errors) start real processes, as do the clock tests.
"""

from __future__ import annotations

import gc
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import threading
import types
from pathlib import Path

from warm_start_client import ADDRESS_VARIABLE

CLIENT = Path(__file__).resolve().parent / "warm_start_client.py"
#: Environment variables the interpreter, numpy, numba, matplotlib or the model read at start or import.
INTERPRETER_PREFIXES = ("PYTHON", "SINGLETRACK_", "NUMBA_", "MPL", "OMP_", "OPENBLAS_", "MKL_", "LC_", "LD_", "XDG_")
INTERPRETER_NAMES = ("HOME", "LANG", "LANGUAGE", "TMPDIR", "TZ")
START_TIMEOUT_S = 180.0


def interpreter_environment(env: dict[str, str]) -> tuple[tuple[str, str], ...]:
    """The part of ``env`` a process has read before its program runs."""
    return tuple(
        sorted(
            (k, v)
            for k, v in env.items()
            if k != ADDRESS_VARIABLE and (k.startswith(INTERPRETER_PREFIXES) or k in INTERPRETER_NAMES)
        )
    )


class WarmStarter:
    """The starters of one pytest process, one per interpreter environment, started when first asked for."""

    def __init__(self, folder: Path) -> None:
        self._folder = folder
        self._started: dict[tuple[tuple[str, str], ...], tuple[subprocess.Popen, str]] = {}

    def environment(self, env: dict[str, str] | None = None) -> dict[str, str]:
        """``env`` with the address of the starter for its interpreter environment (started if need be)."""
        env = dict(os.environ) if env is None else env
        key = interpreter_environment(env)
        if key not in self._started:
            self._started[key] = self._start(env, len(self._started))
        return {**env, ADDRESS_VARIABLE: self._started[key][1]}

    @staticmethod
    def command(args: list[str]) -> list[str]:
        """``[python, *rest]`` as the client's command line (``python`` must be this interpreter)."""
        if not args or args[0] != sys.executable:
            raise ValueError(f"command must start with this interpreter {sys.executable!r}, not {args[:1]!r}")
        return [sys.executable, "-I", "-S", str(CLIENT), *args[1:]]

    def _start(self, env: dict[str, str], index: int) -> tuple[subprocess.Popen, str]:
        address = str(self._folder / f"warm{index}.sock")
        log = self._folder / f"warm{index}.log"
        with log.open("wb") as err:
            proc = subprocess.Popen(
                [sys.executable, __file__, address],
                env={k: v for k, v in env.items() if k != ADDRESS_VARIABLE},
                cwd=self._folder,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=err,
            )
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], START_TIMEOUT_S)
        line = proc.stdout.readline() if ready else b""
        proc.stdout.close()
        if line != b"ready\n":
            proc.kill()
            proc.wait()
            raise RuntimeError(f"the warm starter did not start: {log.read_text(errors='replace')[-3000:]}")
        return proc, address

    def close(self) -> None:
        for proc, _ in self._started.values():
            proc.terminate()
            proc.wait(timeout=30)
        self._started.clear()


# ---- the starter's own process ------------------------------------------------------------------


def _warm_up() -> None:
    """What nearly every child does first: the package, its plots, and the model's kernels from
    the cache (the model part of tools/warm_cache.py)."""
    import matplotlib.pyplot  # noqa: F401

    import singletrack.cli  # noqa: F401
    from script_helpers import load_script

    path = list(sys.path)
    load_script("tools/warm_cache.py").warm(("model",), log=lambda line: None)
    sys.path[:] = path  # the tool puts this checkout's src first; a program sees the interpreter's own path


def _receive_request(conn: socket.socket) -> tuple[dict, list[int]]:
    data, fds, _flags, _addr = socket.recv_fds(conn, 1 << 16, 3)
    while len(data) < 4 or len(data) < 4 + struct.unpack("!I", data[:4])[0]:
        chunk = conn.recv(1 << 16)
        if not chunk:
            raise ConnectionError("the client closed the connection mid-request")
        data += chunk
    return json.loads(data[4:]), fds


def _supervise(conn: socket.socket, pid: int) -> None:
    """The fork between the starter and the program: forwards signals, reports the exit, never returns."""
    pidfd = os.pidfd_open(pid)
    while True:
        readable, _, _ = select.select([conn, pidfd], [], [])
        if pidfd in readable:
            _, status = os.waitpid(pid, 0)
            conn.sendall(b"X" + struct.pack("!i", os.waitstatus_to_exitcode(status)))
            os._exit(0)
        data = conn.recv(64)
        if not data:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os._exit(0)
        for (number,) in struct.iter_unpack("!i", data[: len(data) // 4 * 4]):
            os.kill(pid, number)


def serve(address: str) -> dict:
    """Accept requests until the parent goes; returns only in a program's own process, with its request."""
    key = interpreter_environment(dict(os.environ))
    parent = os.getppid()
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(address)
    listener.listen(64)
    listener.settimeout(1.0)
    print("ready", flush=True)
    while os.getppid() == parent:
        try:
            conn, _ = listener.accept()
        except TimeoutError:
            continue
        if os.fork() != 0:
            conn.close()
            continue
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        listener.close()
        conn.settimeout(None)
        request, fds = _receive_request(conn)
        if interpreter_environment(request["env"]) != key:
            conn.sendall(b"P")
            os._exit(0)
        pid = os.fork()
        if pid != 0:
            for fd in fds:
                os.close(fd)
            _supervise(conn, pid)
        conn.close()
        for target, fd in enumerate(fds):
            os.dup2(fd, target)
        for fd in fds:
            if fd > 2:
                os.close(fd)
        return request
    sys.exit(0)


def _fresh_random_state() -> None:
    """A fresh process seeds its random generators from the system; a fork would share the starter's."""
    import random

    import numpy as np

    random.seed()
    np.random.seed()


def _forget_module(name: str) -> None:
    """``-m NAME`` runs NAME's code as ``__main__``: the warm-up's import of it must not be there."""
    sys.modules.pop(name, None)
    parent, _, child = name.rpartition(".")
    if parent in sys.modules and hasattr(sys.modules[parent], child):
        delattr(sys.modules[parent], child)


def run_as_python(request: dict) -> None:
    """The request's ``python ARGS`` in this process, from the point where the interpreter runs the program."""
    import runpy

    args: list[str] = request["argv"]
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    _fresh_random_state()
    if args[0] == "-m":
        _forget_module(args[1])
        sys.argv = ["-m", *args[2:]]
        sys.path[0] = os.getcwd()
        runpy._run_module_as_main(args[1], alter_argv=True)  # type: ignore[attr-defined]
        return
    main = types.ModuleType("__main__")
    if args[0] == "-c":
        sys.argv = ["-c", *args[2:]]
        sys.path[0] = ""
        source, filename = args[1], "<string>"
    else:
        sys.argv = list(args)
        sys.path[0] = os.path.dirname(os.path.realpath(args[0]))
        filename = os.path.abspath(args[0])
        main.__file__ = filename
        source = Path(filename).read_bytes()
    main.__dict__["__builtins__"] = __builtins__
    sys.modules["__main__"] = main
    exec(compile(source, filename, "exec"), main.__dict__)


if __name__ == "__main__":
    _warm_up()
    gc.collect()
    gc.freeze()
    if threading.active_count() != 1:
        sys.exit(f"the warm-up started threads {threading.enumerate()}; a fork of it would not be safe")
    run_as_python(serve(sys.argv[1]))
