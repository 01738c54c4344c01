"""The drive's web doors and connections under misuse (issue #24, items 4 and 5).

Plain HTTP against the web process on 127.0.0.1 (a real ``singletrack serve`` child runs the
car): requests from elsewhere change nothing, the devices file stays bounded, and idle, slow
or stalled clients neither pile up threads nor starve the driver's controls. The server is
started with a short request timeout (1 s) so that timeouts are seen in seconds; waits are
hang guards, never speed limits.
"""

import contextlib
import http.client
import http.server
import json
import logging
import select
import socket
import threading
import time

import pytest

from drive_helpers import open_stream
from extras_helpers import need, need_chromium
from realtime_helpers import wait_until
from singletrack.drive import devices as dev
from singletrack.drive.app import MAX_BODY, TOKEN_HEADER, Drive, DriveConfig
from singletrack.realtime import protocol as pr

TIMEOUT_S = 1.0
MAX_CONN = 16
MAX_STREAMS = 4


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("drive-doors")
    cfg = DriveConfig(
        port=0,
        track="skidpad",
        device_file=str(tmp / "devices.json"),
        request_timeout_s=TIMEOUT_S,
        max_connections=MAX_CONN,
        max_streams=MAX_STREAMS,
    )
    d = Drive(cfg)
    d.start()
    yield d
    d.close()


def addr(drive):
    host, port = drive.http.server_address[:2]
    return host, port


def own(drive):
    host, port = addr(drive)
    return f"{host}:{port}"


def good_headers(drive):
    return {"Host": own(drive), "Content-Type": "application/json", TOKEN_HEADER: drive.token}


def call(drive, method, path, body=None, headers=None):
    """One request with exactly these headers (http.client adds no Host of its own)."""
    conn = http.client.HTTPConnection(*addr(drive), timeout=10)
    conn.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
    raw = b"" if body is None else body if isinstance(body, bytes) else json.dumps(body).encode()
    hdrs = dict(headers if headers is not None else good_headers(drive))
    if method == "POST":
        hdrs.setdefault("Content-Length", str(len(raw)))
    for k, v in hdrs.items():
        conn.putheader(k, v)
    conn.endheaders()
    if raw:
        conn.send(raw)
    r = conn.getresponse()
    data = r.read()
    conn.close()
    return r, data


def error_of(data):
    err = json.loads(data)["error"]
    assert "\n" not in err
    return err


HIJACK = {"id": "Wheel H", "settings": {"steer_gain": 5.0, "lock_deg": 90}}


def stored(drive):
    return drive.session.store.path.read_bytes()


@pytest.fixture
def wheel_stored(drive):
    r, data = call(drive, "POST", "/api/settings", {"id": "Wheel H", "settings": {"lock_deg": 900}})
    assert r.status == 200, data
    return stored(drive)


@pytest.mark.parametrize(
    "change, status, words",
    [
        ({"Origin": "http://127.0.0.1:1"}, 403, "Origin"),
        ({"Origin": "null"}, 403, "Origin"),
        ({"Content-Type": "text/plain;charset=UTF-8"}, 415, "application/json"),
        ({"Content-Type": None}, 415, "application/json"),
        ({TOKEN_HEADER: None}, 403, TOKEN_HEADER),
        ({TOKEN_HEADER: "not-the-token"}, 403, TOKEN_HEADER),
        ({"Host": "rebound.example.com:{port}"}, 403, "Host"),
        ({"Host": "127.0.0.1:1"}, 403, "Host"),
        ({"Host": None}, 403, "Host"),
        ({"Sec-Fetch-Site": "same-site"}, 403, "Sec-Fetch-Site"),
    ],
)
def test_a_refused_post_changes_nothing(drive, wheel_stored, change, status, words):
    headers = good_headers(drive)
    for k, v in change.items():
        if v is None:
            headers.pop(k)
        else:
            headers[k] = v.format(port=addr(drive)[1])
    r, data = call(drive, "POST", "/api/settings", HIJACK, headers)
    assert r.status == status and words in error_of(data)
    assert stored(drive) == wheel_stored
    assert drive.session.store.settings["Wheel H"].lock_deg == 900


def test_the_page_origin_and_localhost_may_post(drive, wheel_stored):
    port = addr(drive)[1]
    for host in (own(drive), f"localhost:{port}"):
        headers = {**good_headers(drive), "Host": host, "Origin": f"http://{host}", "Sec-Fetch-Site": "same-origin"}
        r, data = call(drive, "POST", "/api/settings", {"id": "Wheel H", "settings": {"lock_deg": 540}}, headers)
        assert r.status == 200, data
    assert drive.session.store.settings["Wheel H"].lock_deg == 540


def test_a_too_large_body_is_refused_unread(drive, wheel_stored):
    headers = {**good_headers(drive), "Content-Length": str(MAX_BODY + 1)}
    r, data = call(drive, "POST", "/api/settings", None, headers)  # the body is never sent
    assert r.status == 413 and str(MAX_BODY) in error_of(data)
    assert r.getheader("Connection") == "close"
    assert stored(drive) == wheel_stored


def test_the_stream_needs_the_token_and_claims_nothing_without(drive):
    wait_until(lambda: drive.session.owner is None, 10.0, "no owner")
    r, data = call(drive, "GET", "/api/stream?tab=intruder", headers={"Host": own(drive)})
    assert r.status == 403 and "token" in error_of(data)
    r, data = call(drive, "GET", "/api/stream?tab=intruder&token=wrong", headers={"Host": own(drive)})
    assert r.status == 403
    assert drive.session.owner is None


def test_page_carries_the_token_and_forbids_framing(drive):
    r, html = call(drive, "GET", "/", headers={"Host": own(drive)})
    assert r.status == 200 and drive.token.encode() in html and b"__SINGLETRACK_TOKEN__" not in html
    for path in ("/", "/static/drive.js", "/api/config", "/api/nothing"):
        r, _ = call(drive, "GET", path, headers={"Host": own(drive)})
        assert r.getheader("X-Frame-Options") == "DENY", path
        csp = r.getheader("Content-Security-Policy")
        assert "frame-ancestors 'none'" in csp and "default-src 'self'" in csp, path
        assert r.getheader("X-Content-Type-Options") == "nosniff", path
    r, html = call(drive, "GET", "/", headers={"Host": f"rebound.example.com:{addr(drive)[1]}"})
    assert r.status == 403 and drive.token.encode() not in html


def test_devices_tell_no_paths(drive, wheel_stored):
    r, data = call(drive, "GET", "/api/devices", headers={"Host": own(drive)})
    assert r.status == 200
    body = json.loads(data)
    assert "Wheel H" in body["settings"] and "file" not in body
    folder = str(drive.session.store.path.parent)
    assert folder.encode() not in data and b"devices.json" not in data
    samples = {"rest": [0.0, 1.0], "left": [-1.0, 1.0], "right": [1.0, 1.0]}
    r, data = call(drive, "POST", "/api/calibrate", {"id": "Wheel H", "samples": samples})
    assert r.status == 200 and folder.encode() not in data


@pytest.mark.parametrize(
    "method, path, status",
    [
        ("GET", "/api/nothing", 404),
        ("GET", "/etc/passwd", 404),
        ("GET", "/static/../app.py", 404),
        ("POST", "/api/nothing", 404),
        ("POST", "/", 404),
        ("PUT", "/api/settings", 405),
        ("DELETE", "/api/settings", 405),
        ("OPTIONS", "/api/controls", 405),
        ("BREW", "/", 501),
    ],
)
def test_only_the_documented_paths_answer(drive, method, path, status):
    r, data = call(drive, method, path, b"{}" if method == "POST" else None)
    assert r.status == status
    assert error_of(data)
    assert r.getheader("X-Frame-Options") == "DENY"


def test_a_garbled_request_line_is_a_json_400(drive):
    with socket.create_connection(addr(drive), timeout=10) as s:
        s.sendall(b"NOT A REQUEST AT ALL\r\n\r\n")
        reply = recv_all(s)
    head, _, body = reply.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 400") and "error" in json.loads(body)


def forget_all(drive):
    for did in list(drive.session.store.device_ids()):
        assert call(drive, "POST", "/api/settings", {"id": did, "forget": True})[0].status == 200


@pytest.fixture
def empty_store(drive):
    forget_all(drive)
    yield drive.session.store
    forget_all(drive)


def test_the_devices_file_is_bounded(drive, empty_store):
    store = empty_store
    for i in range(dev.MAX_DEVICES):
        r, data = call(drive, "POST", "/api/settings", {"id": f"Pad {i:02d}", "settings": {"steer_gain": 2.0}})
        assert r.status == 200, data
    full = stored(drive)
    assert len(json.loads(full)["devices"]) == dev.MAX_DEVICES
    r, data = call(drive, "POST", "/api/settings", {"id": "Pad one too many", "settings": {"steer_gain": 2.0}})
    assert r.status == 400 and f"at most {dev.MAX_DEVICES}" in error_of(data)
    samples = {"rest": [0.0, 1.0], "left": [-1.0, 1.0], "right": [1.0, 1.0]}
    r, data = call(drive, "POST", "/api/calibrate", {"id": "Pad one too many", "samples": samples})
    assert r.status == 400 and f"at most {dev.MAX_DEVICES}" in error_of(data)
    assert stored(drive) == full and "Pad one too many" not in store.device_ids()
    r, _ = call(drive, "POST", "/api/settings", {"id": "Pad 00", "settings": {"steer_gain": 3.0}})
    assert r.status == 200  # a known device may still change
    long_id = "W" * (dev.MAX_ID_CHARS + 1)
    r, data = call(drive, "POST", "/api/settings", {"id": "Pad 01", "forget": True})
    assert r.status == 200
    r, data = call(drive, "POST", "/api/settings", {"id": long_id, "settings": {}})
    assert r.status == 400 and str(dev.MAX_ID_CHARS) in error_of(data)
    r, data = call(drive, "POST", "/api/settings", {"id": "Pad new", "settings": {}})
    assert r.status == 200  # room again after a forget
    assert len(stored(drive)) < dev.MAX_DEVICE_FILE_BYTES


def test_an_oversized_devices_file_is_one_line(tmp_path):
    path = tmp_path / "devices.json"
    path.write_text(json.dumps({"version": 1, "devices": {}, "pad": "x" * dev.MAX_DEVICE_FILE_BYTES}))
    with pytest.raises(dev.DeviceError, match=f"at most {dev.MAX_DEVICE_FILE_BYTES}"):
        dev.DeviceStore(path)
    many = {f"d{i}": {"settings": {"steer_gain": 1.0}} for i in range(dev.MAX_DEVICES + 1)}
    path.write_text(json.dumps({"version": 1, "devices": many}))
    with pytest.raises(dev.DeviceError, match=f"at most {dev.MAX_DEVICES}"):
        dev.DeviceStore(path)


# ---------------------------------------------------------------------------- connections


@pytest.mark.parametrize(
    "kwargs, words",
    [({"request_timeout_s": 0.0}, "request_timeout_s"), ({"max_connections": 0}, "max_connections")],
)
def test_bad_connection_limits_are_one_line(kwargs, words):
    from singletrack.drive.app import DriveError, make_http_server

    with pytest.raises(DriveError, match=words):
        make_http_server("127.0.0.1", 0, **kwargs)


def recv_all(sock, guard_s=10.0):
    """Everything the server sends until it closes the connection (a reset counts as closed)."""
    sock.settimeout(guard_s)
    out = b""
    while True:
        try:
            chunk = sock.recv(65536)
        except ConnectionResetError:
            return out
        if not chunk:
            return out
        out += chunk


def test_idle_connections_are_bounded_and_closed(drive):
    wait_until(lambda: drive.http.connections == 0, 10.0, "no connection served")
    threads0 = threading.active_count()
    refused0 = drive.http.refused
    peak = [0]
    done = threading.Event()

    def sample():
        while not done.is_set():
            peak[0] = max(peak[0], threading.active_count() - 1)  # less this sampler
            time.sleep(0.002)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    socks = [socket.create_connection(addr(drive), timeout=10) for _ in range(200)]
    try:
        replies = [recv_all(s) for s in socks]  # the served ones end after the timeout, the rest at once
        wait_until(lambda: drive.http.connections == 0, 10.0, "the idle ones closed")
    finally:
        done.set()
        sampler.join(5)
        for s in socks:
            s.close()
    assert peak[0] - threads0 <= MAX_CONN
    assert drive.http.peak_connections <= MAX_CONN
    refused = drive.http.refused - refused0
    assert refused > 0 and sum(r.startswith(b"HTTP/1.1 503") for r in replies) == refused
    assert all(r == b"" or r.startswith(b"HTTP/1.1 503") for r in replies)  # an idle one: closed unanswered
    r, _ = call(drive, "GET", "/api/config", headers={"Host": own(drive)})
    assert r.status == 200  # served again


def trickle_closed(drive, first, drip, guard_s=10.0):
    """Send ``first`` then one byte of ``drip`` every 50 ms; True once the server closed."""
    with socket.create_connection(addr(drive), timeout=10) as s:
        s.sendall(first)
        end = time.monotonic() + guard_s
        i = 0
        while time.monotonic() < end:
            readable, _, _ = select.select([s], [], [], 0.05)
            if readable:
                try:
                    if s.recv(65536) == b"":
                        return True
                except ConnectionResetError:
                    return True
                continue
            try:
                s.send(drip[i % len(drip) : i % len(drip) + 1])
            except (BrokenPipeError, ConnectionResetError):
                return True
            i += 1
    return False


def test_a_slowloris_head_is_cut_off(drive):
    head = f"GET /api/config HTTP/1.1\r\nHost: {own(drive)}\r\n".encode()
    assert trickle_closed(drive, head, b"X-Slow: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\r\n")


def test_a_slowloris_body_is_cut_off(drive):
    headers = "".join(f"{k}: {v}\r\n" for k, v in good_headers(drive).items())
    head = f"POST /api/controls HTTP/1.1\r\n{headers}Content-Length: 60000\r\n\r\n".encode()
    assert trickle_closed(drive, head, b" ")


def stalled_stream(drive, tab):
    s = socket.create_connection(addr(drive), timeout=10)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.sendall(f"GET /api/stream?tab={tab}&token={drive.token} HTTP/1.1\r\nHost: {own(drive)}\r\n\r\n".encode())
    return s


class Reader:
    """The driver's event stream, read to the end in a thread as the page does."""

    def __init__(self, drive, tab):
        self.sock, self.f, self.hello = open_stream(drive, tab)
        self.frames = 0
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        try:
            for line in self.f:
                if line.startswith(b"data: "):
                    self.frames += 1
        except (OSError, ValueError):
            pass

    def close(self):
        self.sock.shutdown(socket.SHUT_RDWR)
        self.sock.close()
        self.thread.join(5)


@contextlib.contextmanager
def driving(drive):
    """A driver tab: its stream read in a thread, its controls posted at 50 Hz on one
    keep-alive connection as a browser does; yields the list of answers to the posts."""
    wait_until(lambda: drive.session.owner is None, 10.0, "no owner")
    driver = Reader(drive, "tab-driver")
    assert driver.hello["owner"] is True
    stop = threading.Event()
    posted = []

    def drive_controls():
        conn = http.client.HTTPConnection(*addr(drive), timeout=10)
        seq = 0
        while not stop.is_set():
            seq += 1
            body = json.dumps({"tab": "tab-driver", "seq": seq, "keys": [], "active": True})
            conn.request("POST", "/api/controls", body, good_headers(drive))
            r = conn.getresponse()
            r.read()
            posted.append(r.status)
            time.sleep(0.02)
        conn.close()

    controls = threading.Thread(target=drive_controls, daemon=True)
    controls.start()
    try:
        wait_until(lambda: drive.session.forwarding and drive.session.frame_count > 0, 15.0, "the driver in control")
        wait_until(lambda: not drive.session.frame_flags & pr.FLAG_INPUT_LOST, 5.0, "the watchdog let go")
        yield posted
    finally:
        stop.set()
        controls.join(10)
        driver.close()
    assert driver.frames > 0
    assert len(posted) > 10 and all(s == 204 for s in posted)


def test_a_stalled_stream_is_dropped_and_the_stream_limit_holds(drive):
    with driving(drive):
        stalled = [stalled_stream(drive, f"stalled{i}") for i in range(MAX_STREAMS - 1)]  # the driver has one
        try:
            wait_until(lambda: drive.http.streams == MAX_STREAMS, 10.0, "the streams open")
            r, data = call(drive, "GET", "/api/stream?tab=one-more&token=" + drive.token, headers={"Host": own(drive)})
            assert r.status == 503 and str(MAX_STREAMS) in error_of(data)
            # frames flow and nobody reads them: the writes stall and each is dropped after the timeout
            wait_until(lambda: drive.http.streams == 1, 30.0, "the stalled streams dropped")
        finally:
            for s in stalled:
                s.close()


def test_controls_keep_flowing_while_streams_stall(drive):
    """Many event streams that never read are opened and dropped while the driver drives:
    the server's rows stay driven by the page (counted in frames, not timed)."""
    with driving(drive):
        frames0, lost0 = drive.session.frame_count, drive.session.lost_frames
        answers = []
        peak_streams = 0
        for _ in range(3):  # 3 waves of 100 non-reading streams, each closed after a while
            wave = []
            for i in range(100):
                wave.append(stalled_stream(drive, f"stall{i}"))
                peak_streams = max(peak_streams, drive.http.streams)
            time.sleep(1.0)
            for s in wave:
                answers.append(s.recv(12))
                s.close()
        wait_until(lambda: drive.session.frame_count - frames0 > 2000, 30.0, "rows under load")
        frames, lost = drive.session.frame_count - frames0, drive.session.lost_frames - lost0
    assert lost == 0, f"{lost} of {frames} frames INPUT_LOST while streams stalled"
    assert peak_streams <= MAX_STREAMS
    assert sum(a.startswith(b"HTTP/1.1 503") for a in answers) > 0  # most were refused, quickly


# ---------------------------------------------------------------------------- in Chromium


@pytest.fixture(scope="module")
def chromium():
    sync_api = need("playwright.sync_api", "test")
    chromium = need_chromium()
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"], headless=True)
        yield b
        b.close()


def poll(page, expr, timeout_s=30.0):
    """page.evaluate until truthy (wait_for_function would need eval, which the drive page's CSP forbids)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = page.evaluate(expr)
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {expr}")


def test_a_page_on_another_port_can_neither_post_nor_frame(drive, chromium, wheel_stored, caplog):
    target = f"http://{own(drive)}"
    attack = f"""<!doctype html><iframe id="f" src="{target}/"></iframe><script>
      fetch("{target}/api/settings", {{method: "POST", mode: "no-cors", body: JSON.stringify({json.dumps(HIJACK)})}})
        .then(() => {{ window.done = "sent"; }}, () => {{ window.done = "failed"; }});
    </script>""".encode()

    class Attacker(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(attack)))
            self.end_headers()
            self.wfile.write(attack)

        def log_message(self, *args):
            pass

    evil = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Attacker)
    threading.Thread(target=evil.serve_forever, daemon=True).start()
    context = chromium.new_context()
    try:
        page = context.new_page()
        with caplog.at_level(logging.DEBUG, logger="singletrack.drive"):
            page.goto(f"http://127.0.0.1:{evil.server_address[1]}/")
            poll(page, "window.done")  # "failed" too: the answer is not the other page's to read
            refused = [r.getMessage() for r in caplog.records if "POST /api/settings" in r.getMessage()]
        assert refused and all('" 403 ' in m for m in refused), refused  # the browser sent it, the server refused
        poll(page, "document.readyState === 'complete'")
        framed = [f for f in page.frames if f is not page.main_frame]
        assert framed and not framed[0].url.startswith(target)  # the browser refused to show it framed
    finally:
        context.close()
        evil.shutdown()
        evil.server_close()
    assert stored(drive) == wheel_stored
    assert drive.session.owner is None


def test_the_page_drives_under_its_own_csp(drive, chromium):
    wait_until(lambda: drive.session.owner is None, 10.0, "no owner")
    context = chromium.new_context()
    try:
        page = context.new_page()
        blocked = []
        page.on("console", lambda m: blocked.append(m.text) if "Content Security Policy" in m.text else None)
        page.goto(drive.url)
        s = "window.singletrack"
        poll(page, f"{s}.role === 'driver' && {s}.session && {s}.session.controlled")
        page.keyboard.down("ArrowUp")
        poll(page, "window.singletrack.telemetry.vx_mps > 1")
        page.keyboard.up("ArrowUp")
        assert blocked == []
    finally:
        context.close()
    wait_until(lambda: drive.session.owner is None, 10.0, "the tab let go")
