"""The drive's web process without a browser: endpoints, one owner, stale controls, the log.

A real ``singletrack serve`` child runs the car on its 1 kHz clock; this test talks HTTP to
the web side as the page would.
"""

import http.client
import io
import json
import socket
import sys
import threading
import time

import numpy as np
import pytest

from drive_helpers import open_stream
from realtime_helpers import wait_until
from singletrack.cli import main
from singletrack.drive.app import STALE_S, Drive, DriveConfig, ServerProcess
from singletrack.realtime import protocol as pr
from singletrack.realtime.log import read_log
from singletrack.realtime.replay import replay
from singletrack.signals import OUTPUT_NAMES, U, Y


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("drive")
    cfg = DriveConfig(port=0, track="skidpad", log=str(tmp / "drive.csv"), device_file=str(tmp / "devices.json"))
    d = Drive(cfg)
    d.start()
    d.log_path = tmp / "drive.csv"
    yield d
    d.close()


def request(drive, method, path, body=None):
    host, port = drive.http.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=10)
    headers = {"Content-Type": "application/json", "X-Singletrack-Token": drive.token}  # what the page sends
    conn.request(method, path, body=None if body is None else json.dumps(body).encode(), headers=headers)
    r = conn.getresponse()
    data = r.read()
    conn.close()
    return r.status, data


class Stream:
    """An SSE client holding a tab's stream open (a plain socket, so closing it is closing the tab)."""

    def __init__(self, drive, tab):
        self.sock, self.f, self.hello = open_stream(drive, tab)

    def frame(self):
        while True:
            line = self.f.readline()
            if line.startswith(b"data: "):
                return json.loads(line[6:])

    def close(self):
        self.f.close()
        self.sock.close()


def vx(drive):
    return float(drive.session.frame[Y.VX_MPS])


def test_page_and_config(drive):
    status, html = request(drive, "GET", "/")
    assert status == 200 and b"drive.js" in html
    for name in ("drive.js", "drive.css"):
        assert request(drive, "GET", f"/static/{name}")[0] == 200
    assert request(drive, "GET", "/static/..%2Fapp.py")[0] == 404
    assert request(drive, "GET", "/static/../app.py")[0] == 404
    status, data = request(drive, "GET", "/api/config")
    cfg = json.loads(data)
    assert cfg["outputs"] == list(OUTPUT_NAMES)
    assert cfg["track"]["name"] == "skidpad"
    assert cfg["stale_s"] == STALE_S


def test_bad_requests_get_one_line_errors(drive):
    status, data = request(drive, "POST", "/api/controls", {"tab": "x", "seq": -3})
    assert status in (400, 409)
    host, port = drive.http.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=10)
    conn.request(
        "POST",
        "/api/controls",
        body=b"{not json",
        headers={"Content-Type": "application/json", "X-Singletrack-Token": drive.token},
    )
    r = conn.getresponse()
    assert r.status == 400 and "not JSON" in json.loads(r.read())["error"]
    conn.close()
    status, data = request(drive, "POST", "/api/calibrate", {"id": "pad", "samples": {"rest": [0.0]}})
    assert status == 200  # nothing to find but rest: an empty calibration
    status, data = request(drive, "POST", "/api/calibrate", {"id": "pad", "samples": {"throttle": [1.0]}})
    assert status == 400 and "rest" in json.loads(data)["error"]


def owner_stream(drive, tab):
    """A stream that owns the car, once the previous owner's closed stream has been noticed."""
    wait_until(lambda: drive.session.owner is None, 10.0, "the previous tab to let go")
    s = Stream(drive, tab)
    assert s.hello["owner"] is True
    return s


def drive_keys(drive, tab, keys, seconds, seq0):
    """Post snapshots at 50 Hz as the page does; returns the next seq."""
    seq = seq0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        status, _ = request(drive, "POST", "/api/controls", {"tab": tab, "seq": seq, "keys": keys, "active": True})
        assert status == 204
        seq += 1
        time.sleep(0.02)
    return seq


def test_one_owner_stale_controls_and_a_closed_stream(drive):
    a = owner_stream(drive, "tab-a")
    assert a.hello == {"owner": True, "role": "driver"}
    b = Stream(drive, "tab-b")
    assert b.hello["owner"] is False and b.hello["role"] == "spectator"
    status, data = request(drive, "POST", "/api/controls", {"tab": "tab-b", "seq": 1, "keys": ["ArrowUp"]})
    assert status == 409 and "already driven" in json.loads(data)["error"]
    frame = b.frame()  # a spectator still sees the car
    assert len(frame["y"]) == len(OUTPUT_NAMES) and frame["spectator"] is True

    seq = drive_keys(drive, "tab-a", ["ArrowUp"], 2.0, 1)
    assert vx(drive) > 1.0
    assert drive.session.forwarding
    # stale: no snapshot for longer than STALE_S -> nothing forwarded -> the server's watchdog
    t_last = drive.session.snapshot_wall  # when the server took the last snapshot (monotonic)
    wait_until(lambda: not drive.session.forwarding, 2.0, "the forwarder to stop")
    assert time.monotonic() - t_last >= STALE_S - 0.02
    wait_until(lambda: drive.session.frame_flags & pr.FLAG_INPUT_LOST, 2.0, "the server's watchdog")
    wait_until(lambda: abs(vx(drive)) < 0.01, 20.0, "the car at rest")

    drive_keys(drive, "tab-a", ["ArrowUp"], 0.5, seq)  # control returns at once
    assert not drive.session.frame_flags & pr.FLAG_INPUT_LOST
    assert vx(drive) > 0.1
    a.close()  # the driving tab goes away: released at once, braked to rest
    wait_until(lambda: drive.session.owner is None, 5.0, "the owner to be released")
    wait_until(lambda: drive.session.frame_flags & pr.FLAG_INPUT_LOST, 2.0, "the server's watchdog")
    wait_until(lambda: abs(vx(drive)) < 0.01, 20.0, "the car at rest")
    b.close()
    c = Stream(drive, "tab-c")  # the car is free again
    assert c.hello["owner"] is True
    c.close()
    wait_until(lambda: drive.session.owner is None, 5.0, "the owner to be released")


def test_hidden_page_releases_at_once(drive):
    s = owner_stream(drive, "tab-h")
    seq = drive_keys(drive, "tab-h", ["ArrowUp"], 1.0, 1)
    status, _ = request(drive, "POST", "/api/controls", {"tab": "tab-h", "seq": seq, "keys": [], "active": False})
    assert status == 204
    wait_until(lambda: not drive.session.forwarding, 0.15, "the forwarder to stop for an inactive page")
    wait_until(lambda: drive.session.frame_flags & pr.FLAG_INPUT_LOST, 1.0, "the server's watchdog")
    s.close()


def test_calibration_is_stored_in_the_device_file(drive):
    samples = {"rest": [0.0, 1.0], "throttle": [0.0, -1.0], "left": [-1.0, 1.0], "right": [1.0, 1.0]}
    status, data = request(drive, "POST", "/api/calibrate", {"id": "Wheel X", "samples": samples})
    assert status == 200
    stored = json.loads(drive.session.store.path.read_text())
    assert stored["devices"]["Wheel X"]["calibration"]["throttle"] == {
        "source": "axis",
        "index": 1,
        "rest": 1.0,
        "full": -1.0,
    }
    status, data = request(drive, "POST", "/api/settings", {"id": "Wheel X", "settings": {"lock_deg": 5}})
    assert status == 400 and "lock_deg" in json.loads(data)["error"]


def test_sdl_controllers_and_force_feedback_through_the_session(drive):
    """The SDL route: pads from a polled source join the page's snapshot; feedback follows the frames."""
    from singletrack.drive import devices as dev
    from singletrack.drive.ffb import FfbSettings, ForceFeedback, NullBackend

    wheel = dev.Pad("Logitech G29 Driving Force Racing Wheel (030000006d0400004fc2)", "", [0.0, 1.0, -1.0, 1.0], [])
    levels = []

    class Recorder(NullBackend):
        def set_level(self, level):
            levels.append(level)

    polls = []
    drive.session.pad_source = lambda: polls.append(1) or [wheel]
    drive.session.ffb = ForceFeedback(Recorder(), FfbSettings(damping_nms_per_rad=0.0))
    try:
        s = owner_stream(drive, "tab-sdl")
        seq = drive_keys(drive, "tab-sdl", [], 1.5, 1)  # the page sends no keys: the wheel's throttle drives
        assert vx(drive) > 0.5
        assert drive.session.applied[U.THROTTLE_PEDAL] == 1.0
        assert drive.session.mapper.devices[0]["profile"] == "logitech_wheel_linux"
        wheel.axes[0] = -0.5  # turn left: the aligning torque pulls the wheel back (clockwise, negative)
        drive_keys(drive, "tab-sdl", [], 1.0, seq)
        assert float(drive.session.frame[Y.STEER_DEG]) > 0
        assert min(levels) < 0
        s.close()
        wait_until(lambda: drive.session.owner is None, 5.0, "the owner to be released")
        wait_until(lambda: drive.session.ffb.level == 0, 2.0, "no torque without a driver")
        assert len(polls) > 100
    finally:
        drive.session.pad_source = None
        drive.session.ffb = None


def test_zz_log_replays_bit_for_bit(drive, capsys):
    drive.close()  # the server child writes the rest of its log and stops
    report = replay(drive.log_path)
    assert report.rows > 1000
    assert report.identical, report.first_mismatch
    out = drive.log_path.parent / "replayed"
    assert main(["replay", str(drive.log_path), "--out", str(out)]) == 0  # the command says the same
    assert "identical" in capsys.readouterr().out
    vx_logged = np.concatenate([seg.outputs[:, Y.VX_MPS] for seg in read_log(drive.log_path).segments])
    assert vx_logged.max() > 1.0  # the log holds the drive, not only a car at rest


def test_threads_are_gone_after_close(drive):
    names = {t.name for t in threading.enumerate()}
    assert not {"singletrack-drive-rx", "singletrack-drive-tx", "singletrack-drive-http"} & names


def test_server_sends_to_the_send_address_and_back_to_the_sender_too():
    """``serve --send X --send-to-sender-too`` (what ``drive --send`` uses): both get every output."""
    from singletrack.realtime.server import Server, ServerConfig

    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(5)
    cockpit = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cockpit.bind(("127.0.0.1", 0))
    cockpit.settimeout(5)
    cfg = ServerConfig(
        listen=("127.0.0.1", 0), clock="external", status=False, send=listener.getsockname(), send_to_sender_too=True
    )
    srv = Server(cfg)
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    try:
        u = np.zeros(pr.N_IN)
        u[0] = 1.0
        cockpit.sendto(pr.encode_init(0, u), srv.address)  # the handshake makes this client the owner
        assert pr.decode_header(cockpit.recv(4096)).kind == pr.KIND_INIT_ACK
        for seq in (1, 2, 3):
            cockpit.sendto(pr.encode_input(seq, u), srv.address)
            a, b = listener.recv(4096), cockpit.recv(4096)
            assert a == b and pr.decode_header(a).seq == seq and pr.decode_header(a).kind == pr.KIND_OUTPUT
    finally:
        srv.stop()
        th.join(10)
        srv.close()
        listener.close()
        cockpit.close()


@pytest.mark.parametrize(
    "args, words",
    [
        (["--track", "nowhere"], "track 'nowhere'"),
        (["--vehicle", "nocar"], "vehicle 'nocar'"),
        (["--port", "70000"], "port 70000"),
        (["--send", "host:x"], "address 'host:x'"),
        (["--ffb-gain", "-1"], "'-1'"),
    ],
)
def test_bad_drive_arguments_exit_2_with_one_line(args, words, capsys):
    with pytest.raises(SystemExit) as e:
        code = main(["drive", "--no-browser", *args])
        raise SystemExit(code)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_a_taken_port_is_one_line_before_the_server_starts(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["drive", "--no-browser", "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"127.0.0.1:{port}: cannot bind" in err[-1]


def test_every_page_file_is_package_data():
    """The page's files must ship in the wheel: pyproject's package-data globs cover each one."""
    import fnmatch
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    globs = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["singletrack"]
    pkg = root / "src" / "singletrack"
    files = [p.relative_to(pkg).as_posix() for p in (pkg / "drive" / "static").rglob("*") if p.is_file()]
    assert {"drive/static/index.html", "drive/static/drive.js", "drive/static/drive.css"} <= set(files)
    assert {"drive/static/vendor/three.module.js", "drive/static/vendor/three.LICENSE"} <= set(files)
    for f in files:
        assert any(fnmatch.fnmatch(f, g) for g in globs), f"{f} is not package data"
    for name in ("drive.js", "drive.css", "hud.js", "view3d.js"):
        assert f"/static/{name}" in (pkg / "drive" / "static" / "index.html").read_text()
    # nothing is fetched from elsewhere (three.js's comments cite web pages; the CSP holds it to 'self')
    for f in files:
        if "/vendor/" in f:
            continue
        text = (pkg / f).read_text()
        assert "http://" not in text and "https://" not in text and "//cdn" not in text, f
    # the VERSION note names the release the vendored file says it is
    assert "three.js 0.188.0" in (pkg / "drive" / "static" / "vendor" / "VERSION").read_text()
    assert "const REVISION = '188';" in (pkg / "drive" / "static" / "vendor" / "three.core.js").read_text()


def test_drive_send_streams_the_outputs_while_the_page_drives(tmp_path):
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(10)
    d = Drive(DriveConfig(port=0, send=listener.getsockname(), device_file=str(tmp_path / "devices.json")))
    d.start()
    try:
        s = owner_stream(d, "tab-send")
        drive_keys(d, "tab-send", ["ArrowUp"], 0.5, 1)
        got = [listener.recv(4096) for _ in range(200)]
        assert all(pr.decode_header(g).kind == pr.KIND_OUTPUT and len(g) == pr.OUTPUT_SIZE for g in got)
        times = [float(pr.output_values(g)[Y.TIME_S]) for g in got]
        assert times == sorted(times) and len(set(times)) == len(times)  # one datagram per step, in order
        assert d.session.frame_count > 200  # and the page's own copy still arrives
        s.close()
    finally:
        d.close()
        listener.close()


def test_sdl_route_without_pysdl2_is_one_line(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "sdl2", None)
    assert main(["drive", "--no-browser", "--sdl", "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "PySDL2" in err[0] and "singletrack[sdl]" in err[0]


def test_drive_passes_outsim_and_the_motion_cue_through_to_serve():
    from singletrack.cli import build_parser
    from singletrack.drive.commands import server_passthrough

    parser = build_parser()
    args = parser.parse_args(["drive", "--motion", "--cue-send", "127.0.0.1:9100", "--outsim", "127.0.0.1:9101"])
    extra = server_passthrough(args)
    assert extra == ["--outsim", "127.0.0.1:9101", "--motion", "--cue-send", "127.0.0.1:9100"]
    served = parser.parse_args(["serve", *extra])
    assert served.motion == "" and served.cue_send == ("127.0.0.1", 9100)
    with_file = server_passthrough(parser.parse_args(["drive", "--motion", "my_platform.toml"]))
    assert parser.parse_args(["serve", *with_file]).motion == "my_platform.toml"


def test_a_stopped_server_child_leaves_no_pipe_open():
    """``drive``'s server child: once stopped, the pipe its output came through is closed (it
    was left to the garbage collector, a ResourceWarning per drive)."""
    out = io.StringIO()
    child = ServerProcess(DriveConfig(port=0), out)
    assert child.proc.poll() is None
    child.stop()
    assert child.proc.poll() is not None
    assert child.proc.stdout is not None and child.proc.stdout.closed
