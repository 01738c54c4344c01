"""Server logs: Parquet temporary parts are hidden (any Parquet reader opens the folder
after a kill -9), existing logs are never silently overwritten or dropped, SIGHUP
flushes and stops like SIGTERM."""

import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from extras_helpers import need
from singletrack.realtime import protocol as pr
from singletrack.realtime.log import LogError, ParquetLogWriter, read_log
from singletrack.realtime.server import Server, ServerConfig
from singletrack.signals import INPUT_NAMES, N_OUTPUTS, N_STATE, U

pq = need("pyarrow.parquet", "dask")
ROOT = Path(__file__).resolve().parents[1]


def _row(w, k):
    u = np.zeros(len(INPUT_NAMES))
    w.row(k * 1e-3, k, 0, u, np.full(N_OUTPUTS, float(k)))


def test_parquet_temporary_parts_are_hidden_and_a_leftover_does_not_break_readers(tmp_path, monkeypatch):
    written = []
    real = pq.write_table

    def spy(table, where, *a, **kw):
        written.append(Path(where))
        return real(table, where, *a, **kw)

    monkeypatch.setattr(pq, "write_table", spy)
    folder = tmp_path / "log.parquet"
    w = ParquetLogWriter(folder, {"dt_s": 0.001}, np.zeros(N_STATE))
    for k in range(10):
        _row(w, k)
    w.close()
    assert written and all(p.name.startswith((".", "_")) for p in written), written
    # a kill -9 in the middle of a part leaves its temporary file: readers must not see it
    (folder / written[-1].name).write_bytes(b"PAR1 cut short")
    table = pq.read_table(folder)
    assert table.num_rows == 10
    assert read_log(folder).n_rows == 10


def test_existing_csv_log_is_not_overwritten_without_force(tmp_path):
    log = tmp_path / "drive.csv"
    log.write_text("yesterday's drive\n")
    with pytest.raises(LogError, match="force") as err:
        Server(ServerConfig(listen=("127.0.0.1", 0), status=False, log=str(log)))
    assert "\n" not in str(err.value)
    assert log.read_text() == "yesterday's drive\n"
    srv = Server(ServerConfig(listen=("127.0.0.1", 0), status=False, log=str(log), log_force=True))
    srv.close()
    assert log.read_text().startswith("# singletrack realtime log")


def test_existing_parquet_parts_are_not_dropped_without_force(tmp_path):
    folder = tmp_path / "old.parquet"
    w = ParquetLogWriter(folder, {"dt_s": 0.001}, np.zeros(N_STATE))
    _row(w, 1)
    w.close()
    before = sorted(folder.glob("part-*.parquet"))
    with pytest.raises(LogError, match="force"):
        Server(ServerConfig(listen=("127.0.0.1", 0), status=False, log=str(folder)))
    assert sorted(folder.glob("part-*.parquet")) == before
    srv = Server(ServerConfig(listen=("127.0.0.1", 0), status=False, log=str(folder), log_force=True))
    srv.close()
    assert read_log(folder).n_rows == 0


def test_serve_cli_refuses_an_existing_log(tmp_path):
    log = tmp_path / "x.csv"
    log.write_text("keep me\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "singletrack.cli",
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--log",
            str(log),
            "--duration",
            "0.01",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert r.returncode == 2 and "--force" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert log.read_text() == "keep me\n"


def test_sighup_flushes_and_stops_like_sigterm(tmp_path):
    log = tmp_path / "hup.csv"
    cmd = [
        sys.executable,
        "-m",
        "singletrack.cli",
        "serve",
        "--listen",
        "127.0.0.1:0",
        "--clock",
        "external",
        "--log",
        str(log),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        m = re.search(r"listening on ([\d.]+):(\d+)", proc.stdout.readline())
        address = (m.group(1), int(m.group(2)))
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(10)
        u = [0.0] * len(INPUT_NAMES)
        u[U.CONTACT_KEY] = 1.0
        s.sendto(pr.encode_init(1, u), address)
        s.recv(4096)
        for seq in range(2, 52):
            s.sendto(pr.encode_input(seq, u, pr.FLAG_SEQUENCED), address)
            s.recv(4096)
        s.close()
        time.sleep(0.05)
        proc.send_signal(signal.SIGHUP)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "stopped at sim time" in out
    assert read_log(log).n_rows == 50
