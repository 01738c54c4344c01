"""singletrack ros2: the bridge over DDS, each run in a private network namespace.

No DDS participant is ever created in the pytest process: every bridge and every DDS
client runs in a subprocess under ``unshare --net`` with only its own loopback up,
so nothing reaches a real network (docs/ros2.md#the-network-rule)."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.ros2.config import DEFAULT_INTERFACE, Ros2Error, cyclone_config, domain_from_env
from singletrack.signals import INPUT_NAMES, N_OUTPUTS, OUTPUT_NAMES

SRC = Path(__file__).resolve().parents[1] / "src"
BRIDGE = f"{sys.executable} -c 'import sys; from singletrack.cli import main; sys.exit(main(sys.argv[1:]))' ros2"


#: A private network namespace; without root, inside a user namespace of its own.
UNSHARE = ["unshare", "--net"] if os.geteuid() == 0 else ["unshare", "--net", "--map-root-user"]


def _namespace_ok() -> bool:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    r = subprocess.run([*UNSHARE, "true"], capture_output=True)
    return r.returncode == 0


def test_a_private_network_namespace_can_be_made():
    """Every DDS test below runs in one; the suite needs ``unshare`` and ``ip`` (root, or user namespaces)."""
    assert _namespace_ok(), "needs unshare --net (root or user namespaces) and ip (iproute2)"


# The DDS client: sends commands on a labelled Float64MultiArray topic and collects what
# the bridge publishes. A command with "step": true waits for the odometry it causes.
CLIENT = textwrap.dedent(
    """
    import json, sys, time
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
    from singletrack.ros2 import msgs
    from singletrack.ros2.config import cyclone_config

    plan = json.loads(sys.argv[1])
    domain = Domain(plan.get("domain", 0), cyclone_config())  # kept: its configuration lives with it
    dp = DomainParticipant(plan.get("domain", 0))
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)), Policy.History.KeepLast(10))
    rd = {n: DataReader(dp, Topic(dp, "rt" + name, t), qos=qos) for n, name, t in (
        ("odom", "/singletrack/odom", msgs.Odometry), ("imu", "/singletrack/imu", msgs.Imu),
        ("tf", "/tf", msgs.TFMessage),
        ("joints", "/singletrack/joint_states", msgs.JointState),
        ("outputs", "/singletrack/outputs", msgs.Float64MultiArray), ("clock", "/clock", msgs.Clock))}
    wr = DataWriter(dp, Topic(dp, "rt/singletrack/" + plan["topic"], msgs.Float64MultiArray), qos=qos)
    # a second node (participant) with its own writer, which sends plan["intruder"] after the first step
    dp2 = DomainParticipant(plan.get("domain", 0))
    wr2 = DataWriter(dp2, Topic(dp2, "rt/singletrack/" + plan["topic"], msgs.Float64MultiArray), qos=qos)
    got = {k: [] for k in rd}

    def drain():
        for k, r in rd.items():
            for s in r.take(N=100):
                if not isinstance(s, (msgs.Odometry, msgs.Imu, msgs.JointState, msgs.Float64MultiArray, msgs.Clock,
                                      msgs.TFMessage)):
                    continue
                if k == "odom":
                    p, q, tw = s.pose.pose.position, s.pose.pose.orientation, s.twist.twist
                    got[k].append({"stamp": [s.header.stamp.sec, s.header.stamp.nanosec],
                        "frame": [s.header.frame_id, s.child_frame_id], "p": [p.x, p.y, p.z],
                        "q": [q.x, q.y, q.z, q.w], "v": [tw.linear.x, tw.linear.y, tw.linear.z],
                        "w": [tw.angular.x, tw.angular.y, tw.angular.z]})
                elif k == "tf":
                    got[k].append([{"stamp": [t.header.stamp.sec, t.header.stamp.nanosec],
                        "frame": [t.header.frame_id, t.child_frame_id],
                        "p": [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z],
                        "q": [t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                              t.transform.rotation.w]} for t in s.transforms])
                elif k == "imu":
                    a = s.linear_acceleration
                    got[k].append([a.x, a.y, a.z])
                elif k == "joints":
                    got[k].append([list(s.name), list(s.velocity)])
                elif k == "outputs":
                    got[k].append([[d.label for d in s.layout.dim], list(s.data)])
                else:
                    got[k].append([s.clock.sec, s.clock.nanosec])

    def until(cond, limit=60.0):
        end = time.monotonic() + limit  # a hang guard only
        while not cond():
            if time.monotonic() > end:
                raise SystemExit("timed out: " + json.dumps({k: len(v) for k, v in got.items()}))
            drain()
            time.sleep(0.001)

    until(lambda: wr.get_publication_matched_status().current_count > 0
          and wr2.get_publication_matched_status().current_count > 0
          and all(r.get_subscription_matched_status().current_count > 0 for k, r in rd.items()
                  if k != "clock" or plan.get("lockstep")))
    # the writer can match the bridge's reader a moment before the bridge matches it back, and a
    # volatile topic drops what is written before that: a short settle (docs/ros2.md#commands)
    t_settle = time.monotonic() + 0.5
    until(lambda: time.monotonic() > t_settle)
    def message(cmd):
        return msgs.Float64MultiArray(msgs.MultiArrayLayout(
            [msgs.MultiArrayDimension(l, 1, 1) for l in cmd["labels"]], 0), [float(v) for v in cmd["data"]])

    stepped = 0
    for k, cmd in enumerate(plan["commands"]):
        wr.write(message(cmd))
        if k == 1:
            for c in plan.get("intruder", []):
                wr2.write(message(c))
            t_end = time.monotonic() + 0.2
            until(lambda: time.monotonic() > t_end)
        if cmd.get("step", True):
            stepped += 1
            until(lambda: len(got["odom"]) >= stepped and len(got["outputs"]) >= stepped)
        elif cmd.get("sleep"):
            t_end = time.monotonic() + cmd["sleep"]
            until(lambda: time.monotonic() > t_end)
    if plan.get("lockstep"):
        until(lambda: len(got["clock"]) >= stepped and len(got["imu"]) >= stepped and len(got["joints"]) >= stepped
              and len(got["tf"]) >= stepped)
    print(json.dumps({"client": got}), flush=True)
    if plan.get("done_file"):  # the harness stops the real-time bridge once this is there
        open(plan["done_file"], "w").close()
    # a node that stays until the bridge has stopped: the bridge hands its last samples over at
    # once, instead of waiting out its timeouts on a subscriber that left
    until(lambda: all(r.get_subscription_matched_status().current_count == 0 for r in rd.values()))
    """
)


def run_in_netns(
    tmp_path: Path,
    plan: dict,
    bridge_args: str,
    timeout: float = 240.0,
    code: str = CLIENT,
    python: str = sys.executable,
) -> tuple[dict, dict]:
    """Bridge and client in one private network namespace; their JSON lines back. The
    real-time bridge is stopped (SIGTERM: it prints its summary) once the client is done (it
    has written ``done_file``, or it exited); a lockstep one stops after its --duration (or
    when the client failed)."""
    client = tmp_path / "client.py"
    client.write_text(code)
    start = f'{python} {client} "$(cat {tmp_path / "plan.json"})"'
    if "--lockstep" in bridge_args:
        run = f'{start}; c=$?; [ "$c" -eq 0 ] || kill "$p"; '
    else:
        done = tmp_path / "client_done"
        plan = {**plan, "done_file": str(done)}
        run = (
            f'{start} & k=$!; while [ ! -e {done} ] && kill -0 "$k" 2>/dev/null; do sleep 0.02; done; '
            'kill -TERM "$p"; wait "$k"; c=$?; '
        )
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    script = (
        "ip link set lo up; ip link set lo multicast on; "
        f"{BRIDGE} --json {bridge_args} & p=$!; "
        f'{run}wait "$p"; b=$?; exit $((c + b))'
    )
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("CYCLONEDDS_URI", None)
    r = subprocess.run([*UNSHARE, "sh", "-c", script], capture_output=True, text=True, timeout=timeout, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    client_out = next(x["client"] for x in lines if "client" in x)
    summary = next(x for x in lines if "steps" in x)
    return client_out, summary


def cockpit(**values) -> dict:
    return {"labels": list(values), "data": list(values.values())}


def reference(commands: list[dict]) -> np.ndarray:
    """The same inputs stepped in-process without DDS: one outputs row per command."""
    sim = Simulator("bmw_e90_320i", dt=0.001)
    u = sim.inputs
    rows = []
    for c in commands:
        for name, v in zip(c["labels"], c["data"], strict=True):
            u[INPUT_NAMES.index(name)] = v
        rows.append(sim.step_array(u.copy(), np.zeros(N_OUTPUTS)).copy())
    return np.array(rows)


def _drive_plan(n: int) -> list[dict]:
    cmds = [cockpit(throttle_pedal=0.6, gear_type_switch=1, automatic_gear=6)]
    cmds += [cockpit(throttle_pedal=0.6, steering_wheel=0.3 * min(1.0, i / 50)) for i in range(1, n)]
    return cmds


def test_lockstep_odometry_matches_the_same_inputs_stepped_in_process(tmp_path):
    n = 200
    cmds = _drive_plan(n)
    got, summary = run_in_netns(
        tmp_path, {"topic": "cockpit", "commands": cmds, "lockstep": True}, f"--lockstep --duration {n * 0.001}"
    )
    ref = reference(cmds)
    col = {c: i for i, c in enumerate(OUTPUT_NAMES)}
    assert summary["steps"] == n and summary["commands"] == n and summary["bad"] == 0
    assert len(got["odom"]) == n
    for k, (odom, row) in enumerate(zip(got["odom"], ref, strict=True)):
        assert odom["frame"] == ["odom", "base_link"]
        assert odom["p"] == [row[col["x_m"]], row[col["y_m"]], row[col["z_m"]]]
        assert odom["v"][:2] == [row[col["vx_mps"]], row[col["vy_mps"]]]
        assert odom["w"][2] == pytest.approx(math.radians(row[col["yaw_rate_dps"]]), rel=1e-15, abs=0)
        qx, qy, qz, qw = odom["q"]
        assert 2 * math.atan2(qz, qw) == pytest.approx(math.radians(row[col["heading_deg"]]), abs=1e-12)
        assert odom["stamp"][0] * 1e9 + odom["stamp"][1] == round(row[col["time_s"]] * 1e9)
        assert got["clock"][k] == odom["stamp"]
        # /tf: one odom -> base_link transform per round, the same run's pose to the last bit
        (tf,) = got["tf"][k]
        assert tf["frame"] == ["odom", "base_link"] and tf["stamp"] == odom["stamp"]
        assert tf["p"] == [row[col["x_m"]], row[col["y_m"]], row[col["z_m"]]] and tf["q"] == odom["q"]
    labels, data = got["outputs"][-1]
    assert labels == list(OUTPUT_NAMES) and data == ref[-1].tolist()
    assert ref[-1, col["vx_mps"]] > ref[0, col["vx_mps"]]  # the throttle drives the car forward
    # steering_wheel > 0 is a left turn: yaw rate > 0, y grows (REP 103 y left)
    assert ref[-1, col["yaw_rate_dps"]] > 0 and got["odom"][-1]["p"][1] > 0 and got["odom"][-1]["w"][2] > 0
    names, speeds = got["joints"][-1]
    assert names == ["front_wheel", "rear_wheel", "engine"]
    assert speeds[2] == pytest.approx(ref[-1, col["engine_speed_rpm"]] * math.pi / 30, rel=1e-12)
    # standing on a flat road the accelerometer reads +g up (REP 145)
    assert got["imu"][0][2] == pytest.approx(ref[0, col["az_mps2"]] + 9.81, abs=0.01)


def test_lockstep_twice_gives_identical_messages(tmp_path):
    n = 25
    plan = {"topic": "cockpit", "commands": _drive_plan(n), "lockstep": True}
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, _ = run_in_netns(tmp_path / "a", plan, f"--lockstep --duration {n * 0.001}")
    b, _ = run_in_netns(tmp_path / "b", plan, f"--lockstep --duration {n * 0.001}")
    assert a["odom"] == b["odom"] and a["outputs"] == b["outputs"] and len(a["odom"]) == n


def test_bad_commands_are_dropped_and_counted(tmp_path):
    cmds = [
        cockpit(throttle_pedal=0.2),
        {**cockpit(throttle_pedal=float("nan")), "step": False},
        {**cockpit(brake_pedal=3.0), "step": False},  # out of range
        {**cockpit(warp_drive=1.0), "step": False},  # unknown label
        cockpit(throttle_pedal=0.4),
    ]
    plan = {"topic": "cockpit", "commands": cmds, "lockstep": True}
    got, summary = run_in_netns(tmp_path, plan, "--lockstep --duration 0.002")
    assert summary["bad"] == 3 and summary["commands"] == 2 and summary["steps"] == 2
    good = [cmds[0], cmds[4]]
    ref = reference(good)
    assert [d for _, d in got["outputs"]] == ref.tolist()  # never applied: as if only the good ones came


def test_a_second_commanding_node_is_refused_while_the_first_commands(tmp_path):
    cmds = [cockpit(throttle_pedal=0.3), cockpit(throttle_pedal=0.3), cockpit(throttle_pedal=0.5)]
    intruder = [cockpit(brake_pedal=1.0), cockpit(throttle_pedal=1.0, steering_wheel=-1.0)]
    plan = {"topic": "cockpit", "commands": cmds, "intruder": intruder, "lockstep": True}
    got, summary = run_in_netns(tmp_path, plan, "--lockstep --duration 0.003")
    assert summary["refused"] == 2 and summary["commands"] == 3 and summary["bad"] == 0 and summary["steps"] == 3
    assert [d for _, d in got["outputs"]] == reference(cmds).tolist()  # as if the second node had said nothing


def test_realtime_cockpit_throttle_drives_the_car_and_silence_stops_it(tmp_path):
    # real time: commands at about 50 Hz for about 1.5 s of wall time; only directions are checked
    cmds = [cockpit(throttle_pedal=0.8, gear_type_switch=1, automatic_gear=6)]
    cmds += [{**cockpit(throttle_pedal=0.8), "step": False, "sleep": 0.02} for _ in range(75)]
    cmds[-1]["sleep"] = 1.0  # then quiet for longer than the 0.2 s the bridge waits
    got, summary = run_in_netns(tmp_path, {"topic": "cockpit", "commands": cmds}, "--rate 50 --duration 60")
    vx = [o["v"][0] for o in got["odom"]]
    assert summary["commands"] > len(cmds) // 2 and summary["bad"] == 0
    assert max(vx) > 0.5 and vx[0] < max(vx)
    # held before the first command, and the safe stop again once the client went quiet:
    # the last outputs the client saw, a second after its last command, show the brakes on
    assert summary["stale_events"] >= 2 and summary["stale_steps"] > 0
    labels, data = got["outputs"][-1]
    assert data[labels.index("brake_force_n")] > 0


def test_default_configuration_binds_dds_to_loopback_only():
    xml = cyclone_config()
    assert DEFAULT_INTERFACE == "lo"
    assert '<NetworkInterface name="lo"/>' in xml
    assert "<IgnoreTypeInformation>1.15</IgnoreTypeInformation>" in xml
    assert '<NetworkInterface name="eth0"/>' in cyclone_config("eth0")
    assert "NetworkInterface" not in cyclone_config("auto")
    with pytest.raises(Ros2Error, match="network interface"):
        cyclone_config('lo"/><x')


def test_cli_defaults_to_loopback_and_domain_from_environment(monkeypatch):
    from singletrack.cli import build_parser

    args = build_parser().parse_args(["ros2"])
    assert args.network_interface == "lo" and args.rate == 100.0 and not args.lockstep
    assert domain_from_env({}) == 0 and domain_from_env({"ROS_DOMAIN_ID": "7"}) == 7
    with pytest.raises(Ros2Error, match="ROS_DOMAIN_ID"):
        domain_from_env({"ROS_DOMAIN_ID": "999"})


def by_wire_reference(steering_angle: float, request: float, n: int, initial=None) -> np.ndarray:
    """The by-wire command stepped in-process without DDS: the steering as the documented
    share of the road-wheel stop, the pedals from the gym's controller (singletrack.by_wire)
    fed with the outputs of the step before, as the gym's kernel feeds it."""
    from singletrack.by_wire import ax_low_pass, by_wire_pedals, peak_engine_torque
    from singletrack.signals import CLUTCH_LOCKED

    sim = Simulator("bmw_e90_320i", dt=0.001, initial=initial)
    u = sim.inputs
    col = {c: i for i, c in enumerate(OUTPUT_NAMES)}
    for name, v in (("steering_wheel", steering_angle / math.radians(33.0)), ("gear_type_switch", 1.0)):
        u[INPUT_NAMES.index(name)] = v
    u[INPUT_NAMES.index("automatic_gear")] = 6.0
    u[INPUT_NAMES.index("clutch_pedal")] = 0.0
    y = sim.outputs_array(u, np.zeros(N_OUTPUTS))
    t_peak, ax_f, integral, rows = peak_engine_torque(sim.p, sim.tab), 0.0, 0.0, []
    for _ in range(n):
        ax_f = ax_low_pass(ax_f, y[col["ax_mps2"]], 0.001)
        thr, brk, integral = by_wire_pedals(
            sim.p,
            t_peak,
            request,
            ax_f,
            y[col["vx_mps"]],
            int(y[col["gear"]]),
            y[col["clutch_state"]] == CLUTCH_LOCKED,
            integral,
            0.001,
        )
        u[INPUT_NAMES.index("throttle_pedal")], u[INPUT_NAMES.index("brake_pedal")] = thr, brk
        y = sim.step_array(u.copy(), np.zeros(N_OUTPUTS)).copy()
        rows.append(y)
    return np.array(rows)


def test_by_wire_drives_through_the_gyms_controller(tmp_path):
    n = 150
    wire = [{"labels": ["steering_angle", "acceleration"], "data": [0.05, 1.5]} for _ in range(n)]
    wire.insert(1, {"labels": ["acceleration"], "data": [12.0], "step": False})  # beyond 1 g: dropped
    wire.insert(2, {"labels": ["steering_angle"], "data": [0.7], "step": False})  # beyond 33 deg: dropped
    wire.insert(3, {"labels": ["acceleration"], "data": [float("nan")], "step": False})
    wire.insert(4, {"labels": ["speed"], "data": [150.0], "step": False})  # above 100 m/s: dropped
    got, summary = run_in_netns(
        tmp_path, {"topic": "by_wire", "commands": wire, "lockstep": True}, f"--lockstep --duration {n * 0.001}"
    )
    assert summary["steps"] == n and summary["bad"] == 4 and summary["by_topic"]["by_wire"] == n
    ref = by_wire_reference(0.05, 1.5, n)
    assert [d for _, d in got["outputs"]] == ref.tolist()
    thr = OUTPUT_NAMES.index("engine_torque_nm")
    assert ref[-1, thr] > 0 and ref[-1, OUTPUT_NAMES.index("vx_mps")] > 0  # the request pulls the car off


@pytest.mark.parametrize("request_g", [0.0, -0.3])
def test_the_bridges_by_wire_holds_the_request_like_the_gym(request_g):
    """No DDS: the bridge's ByWire on a Simulator at 20 m/s in 6th, judged from 1.5 s to 3 s
    as the gym's test judges its by-wire mode (docs/gym.md#actions)."""
    from singletrack.ros2.bridge import ByWire

    sim = Simulator("bmw_e90_320i", dt=0.001, initial={"vx_mps": 20.0, "gear": 6})
    u = sim.inputs
    u[INPUT_NAMES.index("gear_type_switch")], u[INPUT_NAMES.index("automatic_gear")] = 1.0, 6.0
    y = sim.outputs_array(u, np.zeros(N_OUTPUTS))
    bw = ByWire(sim)
    bw.request = request_g * 9.81
    ax = []
    for k in range(3000):
        bw.pedals(y, u)
        sim.step_array(u, y)
        if k >= 1500:
            ax.append(y[OUTPUT_NAMES.index("ax_mps2")])
    assert np.mean(ax) == pytest.approx(request_g * 9.81, abs=0.1)
    # and the very pedals of the reference loop above (the gym kernel's wiring of the controller)
    ref = by_wire_reference(0.0, request_g * 9.81, 3000, initial={"vx_mps": 20.0, "gear": 6})
    assert y.tolist() == ref[-1].tolist()


@pytest.mark.parametrize("target", [15.0, 20.0])
def test_a_by_wire_speed_command_reaches_and_holds_the_speed(target):
    """No DDS: the bridge's ByWire with a speed command at 20 m/s in 6th, 12 s."""
    from singletrack.ros2.bridge import ByWire

    sim = Simulator("bmw_e90_320i", dt=0.001, initial={"vx_mps": 20.0, "gear": 6})
    u = sim.inputs
    u[INPUT_NAMES.index("gear_type_switch")], u[INPUT_NAMES.index("automatic_gear")] = 1.0, 6.0
    y = sim.outputs_array(u, np.zeros(N_OUTPUTS))
    bw = ByWire(sim)
    bw.command(("speed", target))
    vx = []
    for _ in range(12000):
        bw.pedals(y, u)
        sim.step_array(u, y)
        vx.append(y[OUTPUT_NAMES.index("vx_mps")])
    assert max(abs(v - target) for v in vx[-2000:]) < 0.2  # the last 2 s
    assert min(vx) > target - 1.0  # no large undershoot on the way
    bw.command(("acceleration", 0.0))  # an acceleration request ends the speed command
    assert bw.speed is None and bw.request == 0.0


def test_a_cyclonedds_uri_in_the_environment_does_not_open_the_bridge(tmp_path):
    # the bridge sets its own configuration: an environment naming another interface is not used
    env = dict(
        os.environ,
        PYTHONPATH=str(SRC),
        CYCLONEDDS_URI="<CycloneDDS><Domain><General><Interfaces>"
        '<NetworkInterface name="eth9"/></Interfaces></General></Domain></CycloneDDS>',
    )
    script = f"ip link set lo up; ip link set lo multicast on; exec {BRIDGE} --json --duration 0.05"
    r = subprocess.run([*UNSHARE, "sh", "-c", script], capture_output=True, text=True, timeout=240, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "interface lo" in r.stderr and json.loads(r.stdout.splitlines()[-1])["steps"] == 50


def test_orientation_quaternion_is_rep103_roll_pitch_yaw():
    from singletrack.ros2.convert import quaternion

    def rot(q):  # rotation matrix of a unit quaternion (x, y, z, w)
        x, y, z, w = q
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )

    def axis(k, a):
        c, s = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][k]
        m = np.eye(3)
        m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
        return m

    roll, pitch, yaw = 0.1, -0.2, 2.5
    assert rot(quaternion(roll, pitch, yaw)) == pytest.approx(axis(2, yaw) @ axis(1, pitch) @ axis(0, roll), abs=1e-12)
    # a nose-down pitch (ISO +) turns the nose (body x) toward -z
    assert (rot(quaternion(0.0, 0.3, 0.0)) @ [1, 0, 0])[2] < 0


def test_commands_are_refused_with_a_reason():
    from singletrack.ros2.convert import CommandError, by_wire_inputs, cockpit_inputs

    u = np.zeros(len(INPUT_NAMES))
    with pytest.raises(CommandError, match="unknown label 'warp'"):
        cockpit_inputs(u, ["warp"], [1.0])
    with pytest.raises(CommandError, match="throttle_pedal = nan"):
        cockpit_inputs(u, ["throttle_pedal"], [float("nan")])
    with pytest.raises(CommandError, match="2 labels for 1 values"):
        cockpit_inputs(u, ["throttle_pedal", "brake_pedal"], [0.1])
    with pytest.raises(CommandError, match="given twice"):
        cockpit_inputs(u, ["brake_pedal", "brake_pedal"], [0.1, 0.2])
    with pytest.raises(CommandError, match="acceleration = -12.0"):
        by_wire_inputs(u, ["acceleration"], [-12.0], 0.5, 9.81)
    with pytest.raises(CommandError, match="steering_angle = 0.6"):
        by_wire_inputs(u, ["steering_angle"], [0.6], 0.5, 9.81)
    with pytest.raises(CommandError, match="speed = -1.0 m/s: allowed"):
        by_wire_inputs(u, ["speed"], [-1.0], 0.5, 9.81)
    with pytest.raises(CommandError, match="acceleration and speed in one message"):
        by_wire_inputs(u, ["speed", "acceleration"], [10.0, 1.0], 0.5, 9.81)
    v, request = by_wire_inputs(u, ["acceleration", "steering_angle"], [-5.0, 0.25], 0.5, 9.81)
    assert request == ("acceleration", -5.0) and v[INPUT_NAMES.index("steering_wheel")] == 0.5  # pedals: controller's
    assert by_wire_inputs(u, ["speed"], [12.5], 0.5, 9.81)[1] == ("speed", 12.5)
    assert by_wire_inputs(u, ["steering_angle"], [0.0], 0.5, 9.81)[1] is None
    assert not u.any()  # the inputs given are never changed


def test_cli_refuses_a_bad_domain_in_one_line(capsys):
    from singletrack.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["ros2", "--domain", "300"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--domain" in err and "0 ... 232" in err


def test_cli_refuses_a_bad_interface_before_starting_anything(capsys):
    from singletrack.cli import main

    assert main(["ros2", "--network-interface", "lo; rm"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "network interface = 'lo; rm'" in err
