"""singletrack ros2 --bag: a rosbag2 (MCAP) of what the bridge publishes and takes.

The bridge runs only through test_ros2's private network namespace (run_in_netns); the
bag is read back here, in the pytest process, which needs no DDS."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import types

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.cli import main
from singletrack.ros2.bag import BAG_TOPICS, BagRecorder, check_bag_dir, read_bag
from singletrack.ros2.config import Ros2Error
from singletrack.signals import INPUT_NAMES, N_OUTPUTS, OUTPUT_NAMES
from test_ros2 import SRC, _drive_plan, cockpit, reference, run_in_netns

N = 120
COL = {c: i for i, c in enumerate(OUTPUT_NAMES)}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One lockstep run with --bag: (commands, what the client received, the summary, the bag)."""
    tmp = tmp_path_factory.mktemp("bag")
    cmds = _drive_plan(N)
    cmds.insert(5, {**cockpit(brake_pedal=3.0), "step": False})  # out of range: dropped, still recorded
    bag = tmp / "run_bag"
    got, summary = run_in_netns(
        tmp, {"topic": "cockpit", "commands": cmds, "lockstep": True}, f"--lockstep --duration {N * 0.001} --bag {bag}"
    )
    return cmds, got, summary, bag


def _by_topic(bag):
    out: dict[str, list] = {}
    for topic, t_ns, msg in read_bag(bag):
        out.setdefault(topic, []).append((t_ns, msg))
    return out


def test_bag_odometry_is_what_the_client_received(recorded):
    cmds, got, summary, bag = recorded
    assert summary["steps"] == N and summary["bad"] == 1
    msgs = _by_topic(bag)
    odom = msgs["/singletrack/odom"]
    assert len(odom) == N == len(got["odom"])
    for (t_ns, m), seen in zip(odom, got["odom"], strict=True):
        p, q, tw = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
        assert [m.header.stamp.sec, m.header.stamp.nanosec] == seen["stamp"]
        assert [m.header.frame_id, m.child_frame_id] == seen["frame"]
        assert [p.x, p.y, p.z] == seen["p"] and [q.x, q.y, q.z, q.w] == seen["q"]
        assert [tw.linear.x, tw.linear.y, tw.linear.z] == seen["v"]
        assert [tw.angular.x, tw.angular.y, tw.angular.z] == seen["w"]
        assert t_ns == seen["stamp"][0] * 10**9 + seen["stamp"][1]  # lockstep: the simulation time
    # the outputs topic: every step's row, equal to the same inputs stepped in process
    good = [c for c in cmds if c.get("step", True)]
    rows = np.array([m.data for _, m in msgs["/singletrack/outputs"]])
    assert rows.tolist() == reference(good).tolist()
    assert [d.label for d in msgs["/singletrack/outputs"][0][1].layout.dim] == list(OUTPUT_NAMES)
    assert len(msgs["/clock"]) == len(msgs["/singletrack/imu"]) == len(msgs["/singletrack/joint_states"]) == N
    # /tf: the odometry's pose, stamp for stamp, odom -> base_link
    for (t_tf, tf), (t_odom, m) in zip(msgs["/tf"], odom, strict=True):
        (ts,) = tf.transforms
        tr, pos = ts.transform.translation, m.pose.pose.position
        assert t_tf == t_odom and (ts.header.frame_id, ts.child_frame_id) == ("odom", "base_link")
        assert [tr.x, tr.y, tr.z] == [pos.x, pos.y, pos.z] and ts.transform.rotation == m.pose.pose.orientation


def test_bag_holds_every_command_taken_including_the_dropped_one(recorded):
    cmds, _got, _summary, bag = recorded
    taken = _by_topic(bag)["/singletrack/cockpit"]
    assert [([d.label for d in m.layout.dim], m.data.tolist()) for _, m in taken] == [
        (c["labels"], [float(v) for v in c["data"]]) for c in cmds
    ]
    # stamped with the bridge's time when taken up: in lockstep the simulation time before the step
    steps_before = np.cumsum([0] + [1 if c.get("step", True) else 0 for c in cmds[:-1]])
    assert [t for t, _ in taken] == [round(k * 1e6) for k in steps_before]


def test_bag_reads_with_mcap_ros2_support(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    _cmds, got, _summary, bag = recorded
    (mcap,) = bag.glob("*.mcap")

    def decoded(topic):
        with mcap.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            return [m for _s, _c, _raw, m in reader.iter_decoded_messages(topics=[topic])]

    odom = decoded("/singletrack/odom")
    assert [[o.pose.pose.position.x, o.pose.pose.position.y] for o in odom] == [s["p"][:2] for s in got["odom"]]
    assert [list(m.data) for m in decoded("/singletrack/outputs")] == [d for _, d in got["outputs"]]


def test_bag_to_log_writes_a_run_csv_that_cue_reads(recorded, tmp_path, capsys):
    cmds, _got, _summary, bag = recorded
    csv = tmp_path / "from_bag.csv"
    assert main(["ros2", "bag-to-log", str(bag), "--out", str(csv)]) == 0
    lines = csv.read_text().splitlines()
    assert lines[0].split(",") == list(OUTPUT_NAMES) and len(lines) == N + 1
    good = [c for c in cmds if c.get("step", True)]
    assert np.loadtxt(lines[1:], delimiter=",").tolist() == reference(good).tolist()  # every digit kept
    assert main(["cue", str(csv), "--out", str(tmp_path / "cue"), "--no-plot"]) == 0
    assert (tmp_path / "cue" / "from_bag_cue.csv").is_file()


def test_bag_bytes_are_the_bytes_the_bridge_sends(tmp_path):
    """ROS 2 CDR by rosbags' definitions equals Cyclone DDS's own serialization of the
    bridge's messages (what goes on the wire), for every topic; no DDS participant."""
    from singletrack.ros2 import msgs
    from singletrack.ros2.bridge import Bridge

    sim = Simulator("bmw_e90_320i", dt=0.001)
    u = sim.inputs
    u[INPUT_NAMES.index("throttle_pedal")] = 0.5
    y = sim.step_array(u, np.zeros(N_OUTPUTS))
    fake = types.SimpleNamespace(msgs=msgs, _stamp_offset=1.7e9, g=9.81)
    rec = BagRecorder(tmp_path / "b")
    out = Bridge.messages(fake, y, True)
    out.append(("by_wire", msgs.labelled({"steering_angle": 0.1, "acceleration": -2.0})))
    assert {k for k, _ in out} | {"cockpit"} == set(BAG_TOPICS)
    for kind, m in out:
        assert rec.serialize(kind, m) == m.serialize(), kind
    rec.close()


def test_an_existing_folder_is_refused_in_one_line(tmp_path, capsys):
    (tmp_path / "old").mkdir()
    assert main(["ros2", "--lockstep", "--bag", str(tmp_path / "old")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists" in err and "--force" in err
    assert main(["ros2", "--force"]) == 2 and "only with --bag" in capsys.readouterr().err
    # --force replaces a bag, never anything else
    (tmp_path / "old" / "notes.txt").write_text("keep me")
    with pytest.raises(Ros2Error, match="not a bag"):
        check_bag_dir(tmp_path / "old", force=True)
    assert (tmp_path / "old" / "notes.txt").read_text() == "keep me"
    rec = BagRecorder(tmp_path / "bag")
    rec.close()
    assert check_bag_dir(tmp_path / "bag", force=True) == tmp_path / "bag" and not (tmp_path / "bag").exists()
    with pytest.raises(Ros2Error, match="does not exist"):
        check_bag_dir(tmp_path / "no" / "bag")


def test_a_bag_left_open_by_a_killed_recorder_gives_a_clear_error(tmp_path, capsys):
    # a process that dies without closing the bag (as SIGKILL would): no DDS needed for that
    code = textwrap.dedent(
        f"""
        import os
        from singletrack.ros2 import msgs
        from singletrack.ros2.bag import BagRecorder
        rec = BagRecorder({str(tmp_path / "bag")!r})
        for k in range(10):
            rec.record("outputs", msgs.labelled({{"time_s": k * 0.001}}), k * 10**6)
        os._exit(0)
        """
    )
    r = subprocess.run(
        [sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(SRC)), capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    assert list((tmp_path / "bag").glob("*.mcap"))  # the messages file is there, its index not
    with pytest.raises(Ros2Error, match="not closed"):
        list(read_bag(tmp_path / "bag"))
    assert main(["ros2", "bag-to-log", str(tmp_path / "bag"), "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no metadata.yaml" in err and not (tmp_path / "x.csv").exists()


def test_realtime_bag_closed_on_sigterm_has_every_publish_round(tmp_path):
    # real time, stopped by SIGTERM once the client is done: the bag is closed and readable
    cmds = [cockpit(throttle_pedal=0.5, gear_type_switch=1, automatic_gear=6)]
    cmds += [{**cockpit(throttle_pedal=0.5), "step": False, "sleep": 0.02} for _ in range(10)]
    bag = tmp_path / "rt_bag"
    _got, summary = run_in_netns(
        tmp_path, {"topic": "cockpit", "commands": cmds}, f"--rate 50 --duration 60 --bag {bag}"
    )
    msgs = _by_topic(bag)
    assert len(msgs["/singletrack/outputs"]) == summary["published"] > 0
    assert len(msgs["/singletrack/cockpit"]) == summary["commands"] > 0
    t = [m.data[0] for _, m in msgs["/singletrack/outputs"]]
    assert np.diff(t) == pytest.approx(0.02, abs=1e-9)  # every 20 ms of simulated time
    # real time: stamps are the wall clock at the start plus the simulation time
    offsets = [t_ns * 1e-9 - m.data[0] for t_ns, m in msgs["/singletrack/outputs"]]
    assert max(offsets) - min(offsets) < 1e-6 and offsets[0] > 1.6e9  # one start time, after 2020
