"""Real-time figures of ``singletrack serve`` on this machine (prints, asserts nothing).

1. Lateness of the internal clock at 1 kHz over ``--seconds`` (default 30; the
   acceptance hold is ``--seconds 60``) while a cockpit process feeds inputs at
   1 kHz and reads every output, optionally with ``--log``.
2. Round trip client -> server -> client against the external clock (lockstep,
   sequenced), ``--round-trips`` datagrams.

    python benchmarks/realtime.py [--seconds 30] [--round-trips 20000] [--log] [--rt-priority 50]

The internal-clock run is made twice: normal scheduling (hybrid sleep + 300 us
spin) and, with ``--rt-priority`` (default 50, 0 skips it), SCHED_FIFO.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from singletrack.realtime import protocol as pr
from singletrack.signals import INPUT_NAMES, U


def start_server(*args):
    cmd = [sys.executable, "-m", "singletrack.cli", "serve", "--listen", "127.0.0.1:0", *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    m = re.search(r"listening on ([\d.]+):(\d+)", line)
    if not m:
        raise SystemExit(f"server did not start: {line!r} {proc.stderr.read()}")
    return proc, (m.group(1), int(m.group(2)))


def inputs(**kw):
    u = np.zeros(len(INPUT_NAMES))
    u[U.CONTACT_KEY] = 1.0
    for k, v in kw.items():
        u[INPUT_NAMES.index(k)] = v
    return u


def steal_ms() -> float:
    """CPU time the hypervisor took from this VM so far (all vCPUs) [ms]; 0 where unknown."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def lateness(seconds: float, log: bool, rt: int | None = None) -> str:
    extra = ["--rt-priority", str(rt)] if rt else []
    tmp = None
    if log:
        tmp = tempfile.TemporaryDirectory()
        extra += ["--log", str(Path(tmp.name) / "bench.csv")]
    proc, addr = start_server("--clock", "internal", "--duration", str(seconds), *extra)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    u = inputs(manual_gear_stick=1, throttle_pedal=0.3, steering_wheel=0.05)
    s.sendto(pr.encode_init(1, u, {"vx_mps": 5.0, "gear": 1}), addr)
    seq, received = 1, 0
    steal0 = steal_ms()
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    next_send = t0
    while proc.poll() is None:
        now = time.perf_counter()
        if now >= next_send:
            seq += 1
            s.sendto(pr.encode_input(seq, u), addr)
            next_send += 1e-3
        while True:
            try:
                s.recv(4096)
                received += 1
            except BlockingIOError:
                break
        time.sleep(max(0.0, min(5e-4, next_send - time.perf_counter())))
    out = proc.stdout.read()
    stolen = steal_ms() - steal0
    s.close()
    if tmp is not None:
        tmp.cleanup()
    summary = "\n".join(
        line for line in out.splitlines() if line.startswith(("singletrack serve: stopped", "internal clock"))
    )
    status = [line for line in out.splitlines() if line.startswith("t ")]
    if proc.returncode != 0:
        return f"internal clock with {' '.join(extra)}: server failed: {proc.stderr.read().strip()}"
    return (
        f"internal clock, {seconds:g} s at 1 kHz{' with --log' if log else ''}"
        f"{f' with --rt-priority {rt}' if rt else ''}: "
        f"{seq - 1} inputs sent, {received} outputs received; load average {load0:.2f} at the start, "
        f"hypervisor steal {stolen:.0f} ms during the run\n{summary}\n"
        f"last status line: {status[-1] if status else '-'}"
    )


def round_trip(n: int) -> str:
    proc, addr = start_server("--clock", "external", "--quiet")
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.connect(addr)
    s.settimeout(1.0)
    u = inputs(throttle_pedal=0.2)
    s.send(pr.encode_init(1, u))
    s.recv(4096)
    rtt = np.empty(n)
    buf = bytearray(pr.encode_input(0, u))
    for i in range(n):
        pr.pack_header(buf, pr.KIND_INPUT, i + 2, pr.FLAG_SEQUENCED)
        t = time.perf_counter()
        s.send(buf)
        s.recv(4096)
        rtt[i] = time.perf_counter() - t
    s.close()
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=20)
    us = rtt * 1e6
    p50, p99, p999 = np.percentile(us, [50, 99, 99.9])
    answer = next((line for line in out.splitlines() if line.startswith("external clock")), "")
    return (
        f"round trip client -> server (external clock, one step) -> client, {n} datagrams: "
        f"p50 {p50:.1f} us, p99 {p99:.1f} us, p99.9 {p999:.1f} us, max {us.max():.1f} us, "
        f"mean {us.mean():.1f} us ({n / rtt.sum():.0f} steps/s lockstep)\n{answer}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--round-trips", type=int, default=20000)
    ap.add_argument("--log", action="store_true", help="also log every row to a CSV file")
    ap.add_argument(
        "--rt-priority", type=int, default=50, help="also measure with SCHED_FIFO at this priority (0: skip)"
    )
    args = ap.parse_args()
    print(round_trip(args.round_trips), flush=True)
    print(lateness(args.seconds, args.log), flush=True)
    if args.rt_priority:
        print(lateness(args.seconds, args.log, args.rt_priority), flush=True)


if __name__ == "__main__":
    main()
