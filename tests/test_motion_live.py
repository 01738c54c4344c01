"""The live cue (``serve --motion``) against the offline cue (``singletrack cue``) of
the server's own log: the same numbers, bit for bit, over real UDP on 127.0.0.1."""

from __future__ import annotations

import math
import re
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

from extras_helpers import need
from realtime_helpers import Receiver
from singletrack.motion.commands import cue_drive
from singletrack.motion.cue import CUE_COLUMNS
from singletrack.realtime.cockpit import run_cockpit
from singletrack.realtime.log import read_log
from singletrack.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
# docs/protocol.md, "Motion cue datagram": the common header, then 25 float64
CUE_FMT = struct.Struct("<4sHHIIII25d")
CUE_FIELDS = (
    ("time_s", "surge_m", "sway_m", "heave_m", "roll_deg", "pitch_deg", "yaw_deg")
    + tuple(f"leg{i}_m" for i in range(1, 7))
    + ("head_vx_mps", "head_vy_mps", "head_vz_mps")
    + ("centroid_x_m", "centroid_y_m", "centroid_z_m", "centroid_vx_mps", "centroid_vy_mps", "centroid_vz_mps")
    + ("platform_roll_rate_dps", "platform_pitch_rate_dps", "platform_yaw_rate_dps")
)
N_CUE_FIELDS = len(CUE_FIELDS)
KIND_CUE = 8

DRIVE = {
    "name": "cue_live",
    "duration_s": 3.0,
    "initial": {"vx_mps": 20.0, "gear": 4},
    "inputs": {
        "manual_gear_stick": 4,
        "throttle_pedal": [[0, 0.3], [1.0, 0.3], [1.1, 0.0]],
        "brake_pedal": [[0, 0], [1.5, 0], [1.6, 0.6]],
        "steer_deg": [[0, 0], [0.3, 2.0], [0.9, -2.0], [1.4, 0.0]],
    },
}


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def test_live_cue_equals_offline_cue_of_the_log(tmp_path):
    log = tmp_path / "live.csv"
    rx = Receiver()
    cmd = [
        sys.executable, "-m", "singletrack.cli", "serve", "--listen", "127.0.0.1:0", "--clock", "external",
        "--motion", "--cue-send", f"{rx.address[0]}:{rx.address[1]}", "--log", str(log), "--quiet",
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        m = re.search(r"listening on ([\d.]+):(\d+)", line)
        assert m, f"no listening line: {line!r}"
        sc = scenario_from_dict(DRIVE, "<test>")
        run_cockpit(sc, (m.group(1), int(m.group(2))), timeout_s=2.0)
    finally:
        proc.terminate()
        proc.wait(20)
        rx.stop()
    packets = [CUE_FMT.unpack(d) for d in rx.datagrams if len(d) == CUE_FMT.size]
    assert all(p[0] == b"STRK" and p[2] == KIND_CUE for p in packets)
    # SIGTERM stops the server: the cue then fades to neutral (FLAG_FADE_OUT, bit 7, after the
    # last step, 1.5 s at 1 ms and one more; tests/test_cue_fade.py checks them), not logged
    fade = [p for p in packets if p[4] & (1 << 7)]
    packets = packets[: len(packets) - len(fade)]
    assert not any(p[4] & (1 << 7) for p in packets) and len(fade) <= 1501
    live = np.array([p[7:] for p in packets])
    n_rows = int(round(DRIVE["duration_s"] / 0.001)) + 1
    assert live.shape == (n_rows, N_CUE_FIELDS)
    assert [p[6] for p in packets] == list(range(1, n_rows + 1))  # count: steps since the reset

    paths = cue_drive(log, out=tmp_path / "cue", plot=False)
    offline = np.loadtxt(paths[0], delimiter=",", skiprows=1)
    header = paths[0].read_text().split("\n", 1)[0].split(",")
    assert tuple(header[:13]) == CUE_FIELDS[:13]
    carried = [header.index(n) for n in CUE_FIELDS]
    assert np.array_equal(_bits(live), _bits(offline[:, carried]))
    logged = read_log(log)
    assert logged.extra_columns == tuple(f"cue_{n}" for n in header)
    extra = np.vstack([s.extra for s in logged.segments])
    assert np.array_equal(_bits(extra), _bits(offline))
    # the cue moved: a braking, steering drive gives pitch and sway
    assert np.abs(offline[:, header.index("pitch_deg")]).max() > 0.5
    assert np.abs(offline[:, header.index("sway_m")]).max() > 0.01


def test_protocol_doc_lists_the_cue_datagram():
    from singletrack.realtime.motion_hook import CUE_FIELDS as fields
    from singletrack.realtime.motion_hook import CUE_LAYOUT_CRC, CUE_SIZE
    from singletrack.realtime.motion_hook import KIND_CUE as kind

    text = (ROOT / "docs" / "protocol.md").read_text()
    section = text[text.index("## Motion cue datagram") :]
    assert fields == CUE_FIELDS and kind == KIND_CUE and CUE_SIZE == CUE_FMT.size == 224
    for i, name in enumerate(fields):
        assert re.search(rf"\|\s*{24 + 8 * i}\s*\|\s*8\s*\|\s*float64\s*\|\s*`{name}`", section), name
    assert f"{CUE_LAYOUT_CRC:#010x}" in section and "kind **8**" in section


def test_cue_goes_to_the_sender_by_default_and_into_a_parquet_log(tmp_path):
    """No --send, no --cue-send: output and cue datagrams both go back to the client;
    a Parquet log carries the cue columns, and cue of that log gives the same numbers."""
    need("pyarrow", "dask")
    from singletrack.realtime import protocol as pr
    from singletrack.realtime.server import Server, ServerConfig
    from singletrack.signals import INPUT_NAMES

    log = tmp_path / "drive.parquet"
    srv = Server(ServerConfig(listen=("127.0.0.1", 0), clock="external", status=False, motion="", log=str(log)))
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(5.0)
    u = np.zeros(len(INPUT_NAMES))
    u[INPUT_NAMES.index("contact_key")] = 1.0
    u[INPUT_NAMES.index("manual_gear_stick")] = 3.0
    cues, outputs = [], 0
    try:
        sock.sendto(pr.encode_init(1, u, {"vx_mps": 15.0, "gear": 3}), srv.address)
        assert pr.decode_header(sock.recv(2048)).kind == pr.KIND_INIT_ACK
        for k in range(400):
            u[INPUT_NAMES.index("steering_wheel")] = 0.3 * math.sin(k * 0.01)
            u[INPUT_NAMES.index("brake_pedal")] = 0.5 if k > 200 else 0.0
            sock.sendto(pr.encode_input(k + 2, u, pr.FLAG_SEQUENCED), srv.address)
            for _ in range(2):  # the output, then the cue of the same step
                d = sock.recv(2048)
                kind = pr.decode_header(d).kind
                if kind == pr.KIND_OUTPUT:
                    outputs += 1
                else:
                    assert kind == KIND_CUE and len(d) == CUE_FMT.size
                    cues.append(CUE_FMT.unpack(d))
    finally:
        sock.close()
        srv.stop()
        th.join(10)
        srv.close()
    assert outputs == len(cues) == 400
    assert [c[3] for c in cues] == list(range(2, 402))  # seq of the input the step answers
    live = np.array([c[7:] for c in cues])
    logged = read_log(log)
    extra = np.vstack([s.extra for s in logged.segments])
    offline = np.loadtxt(cue_drive(log, out=tmp_path / "cue", plot=False)[0], delimiter=",", skiprows=1)
    assert np.array_equal(_bits(extra), _bits(offline))
    header = list(CUE_COLUMNS)
    assert np.array_equal(_bits(live), _bits(offline[:, [header.index(n) for n in CUE_FIELDS]]))
    assert np.abs(offline[:, CUE_FIELDS.index("pitch_deg")]).max() > 0.1


def test_serve_with_a_bad_platform_file_is_one_line(tmp_path, capsys):
    from singletrack.cli import main

    bad = tmp_path / "rig.toml"
    bad.write_text('schema_version = 1\nname = "x"\n')
    assert main(["serve", "--listen", "127.0.0.1:0", "--motion", str(bad), "--duration", "0", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "missing key base.joints_m" in err and str(bad) in err
