"""singletrack ros2: latency from the bridge to a subscriber, and the rates it achieves.

    python benchmarks/ros2_latency.py                 # rclpy node, 100 Hz, 10 s
    python benchmarks/ros2_latency.py --rate 1000 --seconds 5
    python benchmarks/ros2_latency.py --client cyclone   # a Cyclone DDS subscriber instead
    python benchmarks/ros2_latency.py --json FILE      # and write the raw figures

The bridge (real time) and the subscriber run in one private network namespace
(``unshare --net``, only its loopback up; docs/ros2.md#the-network-rule). The subscriber
presses the throttle at 50 Hz on /singletrack/cockpit, so the car drives rather than
standing in the safe stop, and takes every /singletrack/odom and /singletrack/imu message;
a message's latency is its receive time (wall clock) minus its header stamp, which is the
wall time at which its 1 ms step was due (the bridge's start plus the simulation time): so
it holds the pacer's lateness, the step, the serialization, DDS over loopback and the
subscriber's own executor. The rates are the messages received per second of wall time.
The rclpy node needs the Python of the ``ros2-node`` extra (``.venv-ros``, or
``SINGLETRACK_ROS_PYTHON``; docs/ros2.md#a-real-ros-2-node). Figures, not tests.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
UNSHARE = ["unshare", "--net"] if os.geteuid() == 0 else ["unshare", "--net", "--map-root-user"]

# Both subscribers: collect (topic, stamp_ns, receive_ns) for `seconds` after the first message
# while sending the throttle every 20 ms; then print one JSON line.
COMMON = """
import json, sys, time
seconds, warmup = float(sys.argv[1]), float(sys.argv[2])
rows = {"odom": [], "imu": []}
t_first = None
def take(kind, sec, nsec):
    global t_first
    now = time.time_ns()
    if t_first is None:
        t_first = now
    if now - t_first >= warmup * 1e9:
        rows[kind].append((sec * 1_000_000_000 + nsec, now))
"""

RCLPY = COMMON + textwrap.dedent(
    """
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    rclpy.init()
    node = rclpy.create_node("singletrack_latency")
    for kind, t, topic in (("odom", Odometry, "/singletrack/odom"), ("imu", Imu, "/singletrack/imu")):
        node.create_subscription(t, topic, lambda m, k=kind: take(k, m.header.stamp.sec, m.header.stamp.nanosec), 10)
    pub = node.create_publisher(Float64MultiArray, "/singletrack/cockpit", 10)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=l, size=1, stride=1)
                      for l in ("throttle_pedal", "gear_type_switch", "automatic_gear")]
    msg.data = [0.3, 1.0, 6.0]
    end, t_send = time.monotonic() + 120.0, 0.0  # a hang guard only
    while time.monotonic() < end and (t_first is None or time.time_ns() - t_first < (warmup + seconds) * 1e9):
        if time.monotonic() >= t_send:
            pub.publish(msg)
            t_send = time.monotonic() + 0.02
        rclpy.spin_once(node, timeout_sec=0.002)
    print(json.dumps({"rows": rows, "client": "rclpy " + rclpy.get_rmw_implementation_identifier()}), flush=True)
    """
)

CYCLONE = COMMON + textwrap.dedent(
    """
    from cyclonedds.core import Policy, Qos, ReadCondition, SampleState, ViewState, InstanceState
    from cyclonedds.core import WaitSet
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
    from singletrack.ros2 import msgs
    from singletrack.ros2.config import cyclone_config
    domain = Domain(0, cyclone_config())
    dp = DomainParticipant(0)
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)), Policy.History.KeepLast(10))
    rd = {"odom": DataReader(dp, Topic(dp, "rt/singletrack/odom", msgs.Odometry), qos=qos),
          "imu": DataReader(dp, Topic(dp, "rt/singletrack/imu", msgs.Imu), qos=qos)}
    wr = DataWriter(dp, Topic(dp, "rt/singletrack/cockpit", msgs.Float64MultiArray), qos=qos)
    ws = WaitSet(dp)
    for r in rd.values():
        ws.attach(ReadCondition(r, SampleState.Any | ViewState.Any | InstanceState.Any))
    cmd = msgs.labelled({"throttle_pedal": 0.3, "gear_type_switch": 1.0, "automatic_gear": 6.0})
    end, t_send = time.monotonic() + 120.0, 0.0  # a hang guard only
    while time.monotonic() < end and (t_first is None or time.time_ns() - t_first < (warmup + seconds) * 1e9):
        if time.monotonic() >= t_send:
            wr.write(cmd)
            t_send = time.monotonic() + 0.02
        ws.wait(duration(milliseconds=2))
        for kind, r in rd.items():
            for s in r.take(N=64):
                if isinstance(s, (msgs.Odometry, msgs.Imu)):
                    take(kind, s.header.stamp.sec, s.header.stamp.nanosec)
    print(json.dumps({"rows": rows, "client": "cyclonedds"}), flush=True)
    """
)


def ros_python() -> str:
    return os.environ.get("SINGLETRACK_ROS_PYTHON") or str(ROOT / ".venv-ros" / "bin" / "python")


def machine() -> str:
    """bench.py's machine description (the same CPU, cores, load and OS) as one line."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench import machine as machine_info

    m = machine_info()
    return f"{m['cpu']}, {m['cores']} logical CPUs, load {m.get('load_1min', float('nan')):.1f}, {m['os']}"


def measure(client: str, rate: float, seconds: float, warmup: float) -> dict:
    python, code = (ros_python(), RCLPY) if client == "rclpy" else (sys.executable, CYCLONE)
    if not Path(python).exists():
        raise SystemExit(f"{python}: no such Python; install the ros2-node extra (docs/ros2.md#a-real-ros-2-node)")
    bridge = f"{sys.executable} -c 'import sys; from singletrack.cli import main; sys.exit(main(sys.argv[1:]))' ros2"
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "client.py"
        script.write_text(code)
        sh = (
            "ip link set lo up; ip link set lo multicast on; "
            f"{bridge} --json --rate {rate:g} --duration 600 2>/dev/null & p=$!; "
            f'{python} {script} {seconds} {warmup}; c=$?; kill -TERM "$p"; wait "$p"; exit $c'
        )
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
        env.pop("CYCLONEDDS_URI", None)
        r = subprocess.run([*UNSHARE, "sh", "-c", sh], capture_output=True, text=True, timeout=300, env=env)
    if r.returncode != 0:
        raise SystemExit(f"the run failed ({r.returncode}): {r.stderr[-2000:]}")
    lines = [json.loads(x) for x in r.stdout.splitlines() if x.startswith("{")]
    got = next(x for x in lines if "rows" in x)
    bridge_summary = next(x for x in lines if "steps" in x)
    out: dict = {"client": got["client"], "rate_hz": rate, "bridge_lateness_us": bridge_summary["lateness"]}
    for kind, rows in got["rows"].items():
        a = np.array(rows, dtype=np.int64)
        lat_us = (a[:, 1] - a[:, 0]) / 1e3
        span = (a[-1, 1] - a[0, 1]) / 1e9
        out[kind] = {
            "messages": len(a),
            "rate_hz": (len(a) - 1) / span if span > 0 else float("nan"),
            "stamp_rate_hz": (len(a) - 1) / ((a[-1, 0] - a[0, 0]) / 1e9),
            "p50_us": float(np.percentile(lat_us, 50)),
            "p99_us": float(np.percentile(lat_us, 99)),
            "p999_us": float(np.percentile(lat_us, 99.9)),
            "max_us": float(lat_us.max()),
        }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--client", choices=("rclpy", "cyclone"), default="rclpy")
    ap.add_argument("--rate", type=float, default=100.0, help="the bridge's --rate [Hz] (default 100)")
    ap.add_argument("--seconds", type=float, default=10.0, help="measured wall time [s] (default 10)")
    ap.add_argument("--warmup", type=float, default=1.0, help="not counted after the first message [s] (default 1)")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    res = measure(args.client, args.rate, args.seconds, args.warmup)
    res["machine"] = machine()
    print(f"machine: {res['machine']}")
    print(f"bridge --rate {args.rate:g}, subscriber {res['client']}, {args.seconds:g} s measured")
    print(f"{'topic':<6} {'msgs':>6} {'rate Hz':>8} {'p50 ms':>8} {'p99 ms':>8} {'p99.9 ms':>9} {'max ms':>8}")
    for kind in ("odom", "imu"):
        f = res[kind]
        print(
            f"{kind:<6} {f['messages']:>6} {f['rate_hz']:>8.1f} {f['p50_us'] / 1e3:>8.3f} "
            f"{f['p99_us'] / 1e3:>8.3f} {f['p999_us'] / 1e3:>9.3f} {f['max_us'] / 1e3:>8.3f}"
        )
    lat = res["bridge_lateness_us"]
    if lat:
        print("bridge wake-up lateness [us]: " + ", ".join(f"{k} {v:g}" for k, v in lat.items()))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
