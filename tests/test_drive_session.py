"""The drive session lives as long as ``singletrack drive`` runs (issue #22 items 1 and 6).

In real headless Chromium (Debian's ``chromium`` through Playwright): a page opened 10 s after
the start drives the car, a reload drives it again, a page opened after the server's session
timeout drives it, a second tab watches and takes over when the driver leaves, and a server
session that ended (the server stopped for longer than its session timeout, as on a machine
that slept) is started again by the web process. Then the CLI: ``--log`` on an existing file,
a server child that fails, a browser that cannot be opened, the safe-stop warning only when it
applies. Waits poll with generous timeouts; the only fixed waits are the issue's own figures.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from drive_helpers import FRAME_CAP_SCRIPT, PAGE_SCALE
from extras_helpers import need, need_chromium
from realtime_helpers import SLEEP_ONLY, client_socket, server_thread
from realtime_helpers import wait_until as _wait_until
from singletrack.drive.app import SESSION_LOST_S, Drive, DriveConfig
from singletrack.realtime import protocol as pr
from singletrack.realtime.replay import replay
from singletrack.realtime.server import ServerConfig
from singletrack.signals import N_INPUTS, U

WAIT_MS = 30_000
#: The server's default session timeout: the drive keeps its defaults here.
SESSION_TIMEOUT_S = ServerConfig().session_timeout_s
SRC = str(Path(__file__).resolve().parents[1] / "src")


# ---------------------------------------------------------------------------- the page


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("drive")
    d = Drive(DriveConfig(port=0, device_file=str(tmp / "devices.json"), server_args=SLEEP_ONLY))
    d.start()
    d.started = time.monotonic()
    yield d
    d.close()


@pytest.fixture(scope="module")
def browser():
    sync_api = need("playwright.sync_api", "test")
    chromium = need_chromium()
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"], headless=True)
        yield b
        b.close()


def wait_until(pred, timeout_s=30.0, what="condition"):
    _wait_until(pred, timeout_s, what, poll_s=0.02)


DRIVING = (
    "window.singletrack.connected && window.singletrack.role === 'driver' && window.singletrack.session"
    " && window.singletrack.session.controlled"
)


def new_page(browser, url):
    # Playwright's wait_for_function evaluates its string with eval, which the page's CSP forbids
    context = browser.new_context(
        viewport={"width": 1280, "height": 800}, device_scale_factor=PAGE_SCALE, bypass_csp=True
    )
    context.add_init_script(FRAME_CAP_SCRIPT)
    page = context.new_page()
    page.goto(url)
    return page


def drives(page, vx_mps=2.0):
    """The page has the car: Backspace puts it at the start at rest, Up then speeds it up."""
    page.wait_for_function(DRIVING, timeout=WAIT_MS)
    page.keyboard.down("Backspace")
    page.wait_for_function("window.singletrack.inputs.reset_button === 1", timeout=WAIT_MS)
    page.keyboard.up("Backspace")
    page.wait_for_function("Math.abs(window.singletrack.telemetry.vx_mps) < 1e-6", timeout=WAIT_MS)
    page.keyboard.down("ArrowUp")
    page.wait_for_function(f"window.singletrack.telemetry.vx_mps > {vx_mps}", timeout=WAIT_MS)
    page.keyboard.up("ArrowUp")


def close(page):
    page.context.close()


@pytest.mark.slow
def test_a_page_opened_10_s_after_start_drives_and_a_reload_drives_again(drive, browser):
    time.sleep(max(0.0, drive.started + 10.0 - time.monotonic()))  # the figure, twice the session timeout
    wait_until(lambda: drive.session.owner is None, 10.0, "no page to drive")
    page = new_page(browser, drive.url)
    drives(page)
    page.reload()
    drives(page)
    assert drive.session.sessions == 1  # the server's session lived on; nothing was restarted
    close(page)


@pytest.mark.slow
def test_a_page_opened_after_a_closed_one_and_the_session_timeout_drives(drive, browser):
    wait_until(lambda: drive.session.owner is None, 10.0, "no page to drive")
    page = new_page(browser, drive.url)
    drives(page)
    close(page)
    wait_until(lambda: drive.session.owner is None and not drive.session.forwarding, 10.0, "the page let go")
    time.sleep(SESSION_TIMEOUT_S + 1.0)  # no page at all for longer than the server's session timeout
    assert drive.session.frame_flags & pr.FLAG_INPUT_LOST  # the watchdog held the car meanwhile
    page = new_page(browser, drive.url)
    drives(page)
    assert drive.session.sessions == 1
    close(page)


def test_a_second_tab_watches_and_takes_the_car_when_the_driver_leaves(drive, browser):
    wait_until(lambda: drive.session.owner is None, 10.0, "no page to drive")
    page = new_page(browser, drive.url)
    page.wait_for_function(DRIVING, timeout=WAIT_MS)
    other = new_page(browser, drive.url)
    other.wait_for_function("window.singletrack.role === 'spectator' && window.singletrack.frames > 5", timeout=WAIT_MS)
    assert other.is_visible("#taken")
    other.keyboard.down("ArrowUp")  # a spectator's keys drive nothing
    snap = drive.session.snapshot
    assert snap is not None and "ArrowUp" not in snap.keys
    other.keyboard.up("ArrowUp")
    close(page)
    drives(other)  # the watcher takes the controls once the car is free
    close(other)


@pytest.mark.slow
def test_a_session_the_server_ended_is_started_again_without_a_restart(drive, browser):
    """The server stopped for longer than its session timeout (a machine that slept) ends the
    session on waking; the web process sees no outputs and begins a new one where the car stood."""
    assert drive.child is not None
    wait_until(lambda: drive.session.owner is None, 10.0, "no page to drive")
    page = new_page(browser, drive.url)
    drives(page)
    before = drive.session.sessions
    os.kill(drive.child.proc.pid, signal.SIGSTOP)
    try:
        time.sleep(SESSION_TIMEOUT_S + 1.0)
    finally:
        os.kill(drive.child.proc.pid, signal.SIGCONT)
    wait_until(lambda: drive.session.sessions > before, 30.0, "a new server session")
    drives(page)  # the same page, never reloaded
    close(page)


# ---------------------------------------------------------------------------- the web process and the server


def test_an_ended_session_is_started_again_and_the_log_still_replays(tmp_path):
    """The server ended the session (here: a bye on the web process's own socket); the silence
    that follows (or a refusal of an input) makes the web process init again."""
    log = tmp_path / "drive.csv"
    with server_thread(clock="internal", log=str(log)) as srv:
        d = Drive(DriveConfig(port=0, server=srv.address, device_file=str(tmp_path / "devices.json")))
        try:
            wait_until(lambda: d.session.frame_count > 10, 30.0, "outputs")
            d.session.link.sock.send(pr.encode_bye(1))
            wait_until(lambda: d.session.sessions == 2, 10.0 + SESSION_LOST_S, "a new session")
            n = d.session.frame_count
            wait_until(lambda: d.session.frame_count > n + 10, 10.0, "outputs again")
            assert srv.stats.sessions == 2 and srv.stats.inits == 2
        finally:
            d.close()
    report = replay(log)
    assert report.rows > 100 and report.identical, report.first_mismatch


def _u(**kw):
    u = [0.0] * N_INPUTS
    u[U.CONTACT_KEY] = 1.0
    for k, v in kw.items():
        u[getattr(U, k.upper())] = v
    return u


def _messages(caplog, needle):
    return [r.getMessage() for r in caplog.records if needle in r.getMessage()]


def test_a_dead_session_logs_one_refused_line_not_one_per_datagram(caplog):
    caplog.set_level(logging.INFO, logger="singletrack.realtime")
    with server_thread(clock="internal", session_timeout_s=0.3) as srv:
        s = client_socket()
        s.sendto(pr.encode_init(1, _u()), srv.address)
        assert pr.decode_header(s.recv(4096)).kind == pr.KIND_INIT_ACK
        wait_until(lambda: srv.stats.session_timeouts == 1, 10.0, "the session to time out")
        for seq in range(30):
            s.sendto(pr.encode_keepalive(seq), srv.address)
            s.sendto(pr.encode_input(seq, _u()), srv.address)
        wait_until(lambda: srv.stats.refused >= 60, 10.0, "the datagrams refused")
        s.close()
    assert srv.stats.refused == 60  # every one counted ...
    assert len(_messages(caplog, "refused")) == 1  # ... one line said


def test_the_safe_stop_warning_only_once_the_owner_has_driven(caplog):
    caplog.set_level(logging.INFO, logger="singletrack.realtime")
    with server_thread(clock="internal") as srv:
        s = client_socket()
        s.sendto(pr.encode_init(1, _u()), srv.address)
        assert pr.decode_header(s.recv(4096)).kind == pr.KIND_INIT_ACK
        for seq in range(5):  # watching only, for longer than the watchdog's timeout
            s.sendto(pr.encode_keepalive(seq), srv.address)
            time.sleep(0.1)
        wait_until(lambda: srv.stats.lost_steps > 200, 10.0, "the watchdog to hold the car")
        assert _messages(caplog, "safe stop") == []
        s.sendto(pr.encode_input(10, _u(throttle_pedal=0.2)), srv.address)
        wait_until(lambda: _messages(caplog, "safe stop"), 10.0, "the warning after the input stops")
        s.close()
    assert len(_messages(caplog, "safe stop")) == 1


# ---------------------------------------------------------------------------- the CLI


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "BROWSER"):
        env.pop(name, None)
    env.update(extra)
    return env


def _drive_cmd(tmp_path, *args):
    return [
        sys.executable,
        "-m",
        "singletrack.cli",
        "drive",
        "--port",
        "0",
        "--device-file",
        str(tmp_path / "devices.json"),
        *args,
    ]


def _no_child_command(text):
    assert "--listen" not in text and "singletrack.cli serve" not in text and sys.executable not in text


def test_log_on_an_existing_file_names_a_way_out_that_exists(tmp_path):
    log = tmp_path / "drive.csv"
    log.write_text("an earlier drive\n")
    r = subprocess.run(
        _drive_cmd(tmp_path, "--log", str(log), "--no-browser"),
        capture_output=True,
        text=True,
        env=_env(),
        timeout=120,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(log) in lines[0] and "exists" in lines[0], r.stderr
    assert "--force" in lines[0]
    _no_child_command(r.stdout + r.stderr)
    assert log.read_text() == "an earlier drive\n"
    usage = subprocess.run(_drive_cmd(tmp_path, "--help"), capture_output=True, text=True, env=_env(), timeout=60)
    assert re.search(r"^\s+--force\b", usage.stdout, re.M)  # the advice is an option drive has


def test_a_server_child_that_fails_is_reported_without_its_command_line(tmp_path):
    r = subprocess.run(
        _drive_cmd(tmp_path, "--motion", str(tmp_path / "no_such_platform.toml"), "--no-browser"),
        capture_output=True,
        text=True,
        env=_env(),
        timeout=300,
    )
    assert r.returncode == 2
    assert "before listening" in r.stderr and "no_such_platform.toml" in r.stderr
    _no_child_command(r.stdout + r.stderr)


def _read_until(proc, pattern, timeout_s, seen):
    """Lines of ``proc``'s merged output into ``seen`` until one matches ``pattern``."""
    found = threading.Event()

    def pump():
        assert proc.stdout is not None
        for line in proc.stdout:
            seen.append(line)
            if re.search(pattern, line):
                found.set()

    threading.Thread(target=pump, daemon=True).start()
    return found.wait(timeout_s)


@pytest.mark.slow
def test_start_with_force_a_browser_that_fails_in_one_line_and_no_safe_stop_warning(tmp_path):
    log = tmp_path / "drive.csv"
    log.write_text("an earlier drive\n")
    noisy = tmp_path / "browser.sh"
    noisy.write_text("#!/bin/sh\necho 'launcher: cannot open display' >&2\necho junk\necho 'more junk' >&2\nexit 3\n")
    noisy.chmod(0o755)
    proc = subprocess.Popen(
        _drive_cmd(tmp_path, "--log", str(log), "--force"),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=_env(BROWSER=str(noisy)),
    )
    seen: list[str] = []
    try:
        assert _read_until(proc, "could not open a browser", 300, seen), "".join(seen)
        time.sleep(1.0)  # ten times the watchdog's timeout: its warning would be out by now
    finally:
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(60)
    text = "".join(seen)
    assert rc == 0, text
    url = re.search(r"open (http://\S+)", text).group(1)
    browser_lines = [line for line in seen if "browser" in line]
    assert browser_lines == [f"singletrack drive: could not open a browser; open {url} in one yourself\n"]
    assert "junk" not in text and "cannot open display" not in text
    assert "safe stop" not in text
    _no_child_command(text)
    assert log.read_text().splitlines()[0] != "an earlier drive"  # --force overwrote it
