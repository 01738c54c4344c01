"""The drive page's 3D view and HUD in headless Chromium (Debian's ``chromium``, WebGL on SwiftShader).

Frames are judged from pixels read back in the page (``singletrack.view3d.probe`` renders one
frame with a given camera and values and returns a grid of RGB samples), never from timing.
"""

import http.client

import numpy as np
import pytest

from drive_helpers import FRAME_CAP_SCRIPT
from extras_helpers import need, need_chromium
from realtime_helpers import SLEEP_ONLY, wait_until
from singletrack.drive.app import Drive, DriveConfig

sync_api = need("playwright.sync_api", "test")
CHROMIUM = need_chromium()

WAIT_MS = 60_000
GL_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
HUD_BOXES = ("#hud-laps", "#hud-map", "#hud-banners", "#hud-wheel", "#hud-dash", "#hud-info")


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("view3d")
    d = Drive(DriveConfig(port=0, device_file=str(tmp / "devices.json"), server_args=SLEEP_ONLY))
    d.start()
    yield d
    d.close()


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=GL_ARGS, headless=True)
        yield b
        b.close()


def open_page(drive, browser, width=1280, height=800):
    """A tab that drives the car, its 3D view and HUD up."""
    wait_until(lambda: drive.session.owner is None, 10.0, "the previous tab to let go")
    context = browser.new_context(viewport={"width": width, "height": height}, bypass_csp=True)
    context.add_init_script(FRAME_CAP_SCRIPT)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.errors = errors
    page.goto(drive.url)
    page.wait_for_function(
        "window.singletrack.role === 'driver' && window.singletrack.telemetry && window.singletrack.view3d"
        " && window.singletrack.hud",
        timeout=WAIT_MS,
    )
    return page


def probe(page, camera, cols=48, rows=40, **override):
    """One frame of camera from the newest telemetry (fields overridden), as rows x cols x 3."""
    js = """([camera, cols, rows, over]) => {
      const S = window.singletrack;
      const r = S.view3d.probe({ ...S.telemetry, ...over }, S.inputs, S.session, camera, cols, rows);
      return r.rgb;
    }"""
    rgb = page.evaluate(js, [camera, cols, rows, override])
    return np.array(rgb, dtype=float).reshape(rows, cols, 3)


def horizon_row(img, col):
    """The first row from the top that is not sky (the sky dome is blue over green or grey)."""
    r, g, b = img[:, col, 0], img[:, col, 1], img[:, col, 2]
    sky = (b > g + 8) & (b > 150) & (b > r)
    not_sky = np.nonzero(~sky)[0]
    assert sky[0] and len(not_sky), "no sky over ground in this column"
    return int(not_sky[0])


def test_vendored_three_is_served_and_other_paths_are_not(drive):
    host, port = drive.url.split("//")[1].rstrip("/").split(":")

    def get(path):
        c = http.client.HTTPConnection(host, int(port), timeout=10)
        c.request("GET", path)
        r = c.getresponse()
        body = r.read()
        c.close()
        return r.status, r.getheader("Content-Type"), body

    status, ctype, body = get("/static/vendor/three.module.js")
    assert status == 200 and ctype.startswith("text/javascript") and b"three.core.js" in body
    assert get("/static/vendor/three.LICENSE")[0] == 200
    for bad in (
        "/static/vendor/../app.py",
        "/static/vendor/.hidden",
        "/static/vendor/",
        "/static/other/drive.js",
        "/static/vendor/vendor/three.core.js",
        "/static/vendor%2f..%2fapp.py",
    ):
        assert get(bad)[0] == 404, bad


def _corner_and_straight(track):
    """Centre-line poses [x, y, heading deg] at the tightest corner and on the straightest bit."""
    c = np.column_stack([track.x_m, track.y_m])
    d = np.diff(np.vstack([c, c[:1]]), axis=0)
    h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    k = np.abs(np.diff(h, append=h[-1])) / np.hypot(*d.T)  # turn per metre from each segment to the next

    def pose(i):
        return {"x_m": float(c[i, 0]), "y_m": float(c[i, 1]), "heading_deg": float(np.degrees(h[i]))}

    flat = np.convolve(k, np.ones(9), mode="same")  # straight over about 36 m, not only at a point
    return pose(int(np.argmax(k))), pose(int(np.argmin(flat[5:-5]) + 5)), 1 / k.max()


@pytest.fixture(scope="class")
def page(drive, browser):
    """One page for a class's tests, closed after its last (the next tab waits for it to let go)."""
    page = open_page(drive, browser)
    yield page
    page.context.close()


class TestOnePage:
    """Frames rendered on demand from one page: these tests only read the view back with values
    of their own (the tyre marks' test, last, clears what it drew), so they share the page and
    its shaders' compile (SwiftShader compiles them in software, a few seconds a page)."""

    def test_each_camera_renders_its_own_non_blank_frame(self, page):
        frames = {cam: probe(page, cam) for cam in ("chase", "driver", "top")}
        for cam, img in frames.items():
            _, counts = np.unique(img.reshape(-1, 3).astype(int), axis=0, return_counts=True)
            share = np.sort(counts)[::-1] / counts.sum()
            assert len(share) >= 3 and share[1] > 0.02, cam  # not one flat colour: a second one covers 2 %
        names = list(frames)
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                assert np.abs(frames[a] - frames[b]).mean() > 10, (a, b)
        # the top-down camera looks at the ground: no sky; the other two see the horizon
        top = frames["top"]
        assert ((top[:, :, 2] > top[:, :, 1] + 8) & (top[:, :, 2] > 150)).mean() < 0.05
        horizon_row(frames["chase"], 2)
        horizon_row(frames["driver"], 2)
        ft = page.evaluate("window.singletrack.view3d.frameTimes()")
        assert ft["n"] > 0 and ft["p50_ms"] >= 0
        assert page.errors == []

    def test_kerbs_line_the_corners_and_not_the_straights(self, drive, page):
        corner, straight, radius = _corner_and_straight(drive.session.track)
        assert radius < 45  # the handling circuit has a corner tighter than the kerb radius
        red = {}
        for name, pose in (("corner", corner), ("straight", straight)):
            img = probe(page, "top", 170, 160, **pose, vx_mps=0.0, vy_mps=0.0, alpha_front_deg=0.0, alpha_rear_deg=0.0)
            red[name] = int(((img[:, :, 0] > 150) & (img[:, :, 1] < 90) & (img[:, :, 2] < 90)).sum())
        assert red["corner"] > 20 and red["straight"] == 0, red

    def test_the_horizon_tilts_with_the_body_roll(self, page):
        rows, cols = 200, 20
        left, right = 3, cols - 4
        tilt = {}
        for roll in (0.0, 8.0, -8.0):
            img = probe(page, "driver", cols, rows, roll_deg=roll, pitch_deg=0.0)
            tilt[roll] = horizon_row(img, left) - horizon_row(img, right)  # > 0: the horizon higher on the right
        assert abs(tilt[0.0]) <= 2
        # ISO roll: right side down; the driver's eye rolls with the body, so the horizon rises on the right
        assert tilt[8.0] > 10 and tilt[-8.0] < -10
        assert abs(tilt[8.0] + tilt[-8.0]) <= 3
        # pitch nose down lowers the view: the horizon moves up the screen
        nose_down = probe(page, "driver", cols, rows, roll_deg=0.0, pitch_deg=5.0)
        level = probe(page, "driver", cols, rows, roll_deg=0.0, pitch_deg=0.0)
        assert horizon_row(nose_down, left) < horizon_row(level, left) - 5

    def test_the_road_climbs_the_handling_circuits_crest(self, page):
        """The driver's eye, level, at the foot of the crest looking up it (north along x = 173.433 m,
        the crest from y = 115 m to 315 m, 4 m high): the road ahead rises above the horizon, so the
        centre of the view meets the ground higher than its sides; on the flat start straight they meet
        it on one row."""
        rows, cols = 200, 40
        level = {"z_m": 0.0, "pitch_deg": 0.0, "roll_deg": 0.0, "vx_mps": 0.0}
        foot = probe(page, "driver", cols, rows, x_m=173.433, y_m=105.0, heading_deg=90.0, **level)
        flat = probe(page, "driver", cols, rows, x_m=0.0, y_m=0.0, heading_deg=0.0, **level)
        side, centre = (2, cols - 3), cols // 2
        assert all(abs(horizon_row(flat, c) - horizon_row(flat, centre)) <= 1 for c in side)
        assert all(horizon_row(foot, centre) <= horizon_row(foot, c) - 3 for c in side)
        assert page.errors == []

    def test_a_sliding_wheel_leaves_tyre_marks(self, page):
        js = """(alpha) => { const S = window.singletrack, t0 = S.telemetry, n0 = S.view3d.tyreMarks;
          for (let i = 1; i <= 20; i++) {  // 20 frames 0.5 m apart at 5 m/s, the rear axle at alpha
            S.telemetry = { ...t0, x_m: t0.x_m + 0.5 * i, heading_deg: 0, vx_mps: 5,
                            alpha_front_deg: 0, alpha_rear_deg: alpha, slip_ratio_front: 0, slip_ratio_rear: 0 };
            window.dispatchEvent(new CustomEvent("singletrack-frame", { detail: S.telemetry }));
          }
          S.telemetry = t0;
          return S.view3d.tyreMarks - n0; }"""
        assert page.evaluate(js, 1.0) == 0  # gripping: no marks
        assert page.evaluate(js, 12.0) > 20  # past the peak (8 deg): both rear wheels mark
        page.evaluate("window.singletrack.view3d.reset()")
        assert page.evaluate("window.singletrack.view3d.tyreMarks") == 0


def test_hud_shows_speed_gear_and_the_camera_keys_switch_views(drive, browser):
    page = open_page(drive, browser)
    page.keyboard.down("ArrowUp")
    page.wait_for_function("window.singletrack.telemetry.vx_mps > 4", timeout=WAIT_MS)
    page.keyboard.up("ArrowUp")
    shown = page.evaluate(
        """() => { const S = window.singletrack, t = S.telemetry;
          S.hud.draw(t, S.inputs, S.session);
          return [document.getElementById('hud-speed').textContent, document.getElementById('hud-gear').textContent,
                  Math.hypot(t.vx_mps, t.vy_mps) * 3.6, t.gear]; }"""
    )
    speed_text, gear_text, kmh, gear = shown
    assert int(speed_text) == round(kmh) and kmh > 14
    assert gear_text == str(round(gear)) and gear >= 1
    assert page.evaluate("window.singletrack.view3d.camera") == "chase"
    page.keyboard.press("Digit2")
    assert page.evaluate("window.singletrack.view3d.camera") == "driver"
    page.keyboard.press("KeyV")
    assert page.evaluate("window.singletrack.view3d.camera") == "top"
    page.keyboard.press("KeyV")
    assert page.evaluate("window.singletrack.view3d.camera") == "chase"
    page.wait_for_function("document.getElementById('hud-view').textContent.startsWith('chase')", timeout=WAIT_MS)
    page.keyboard.down("ArrowDown")
    page.wait_for_function("Math.abs(window.singletrack.telemetry.vx_mps) < 0.05", timeout=WAIT_MS)
    page.keyboard.up("ArrowDown")
    assert page.errors == []
    page.context.close()


def test_off_track_invalid_lap_and_pause_are_flagged(drive, browser):
    page = open_page(drive, browser)
    js = """(over) => { const S = window.singletrack;
      S.hud.draw(S.telemetry, S.inputs, { ...S.session, ...over });
      const shown = (id) => getComputedStyle(document.getElementById(id)).display !== 'none';
      return [shown('hud-offtrack'), shown('hud-invalid'), shown('hud-paused'),
              document.getElementById('hud-delta').textContent, document.getElementById('hud-best').textContent,
              document.getElementById('hud-surface').textContent]; }"""
    off = page.evaluate(
        js,
        {
            "off_track": True,
            "lap_valid": False,
            "paused": True,
            "best_lap_s": 83.456,
            "delta_s": 1.25,
            "surface_front": "grass",
            "surface_rear": "road",
        },
    )
    assert off == [True, True, True, "+1.25", "BEST 1:23.46", "on grass"]
    on = page.evaluate(js, {"off_track": False, "lap_valid": True, "paused": False, "delta_s": -0.5})
    assert on[:4] == [False, False, False, "−0.50"]
    page.context.close()


@pytest.mark.parametrize("size", [(1280, 800), (1920, 1080)])
def test_layout_fits_the_window_without_clipping(drive, browser, size):
    page = open_page(drive, browser, *size)
    page.evaluate("() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)))")
    outside = page.evaluate(
        """([W, H]) => [...document.querySelectorAll('body *')].filter((el) => {
          if (el.closest('.hidden') || el.tagName === 'SCRIPT') return false;
          const r = el.getBoundingClientRect();
          if (r.width === 0 && r.height === 0) return false;
          return r.left < -0.5 || r.top < -0.5 || r.right > W + 0.5 || r.bottom > H + 0.5;
        }).map((el) => el.id || el.tagName)""",
        list(size),
    )
    assert outside == []
    panel = page.evaluate(
        "(() => { const p = document.getElementById('panel'); return [p.scrollHeight, p.clientHeight]; })()"
    )
    assert panel[0] <= panel[1]  # the panel shows all it has, nothing scrolled out of sight
    boxes = page.evaluate(
        "(sels) => sels.map((s) => { const r = document.querySelector(s).getBoundingClientRect();"
        " return [r.left, r.top, r.right, r.bottom]; })",
        list(HUD_BOXES),
    )
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            a, b = boxes[i], boxes[j]
            overlap = a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]
            assert not overlap, (HUD_BOXES[i], HUD_BOXES[j])
    page.context.close()


def test_gauges_panel_hides_and_comes_back(drive, browser):
    page = open_page(drive, browser)
    width = page.evaluate("document.getElementById('world').clientWidth")
    page.keyboard.press("KeyG")
    assert page.evaluate("getComputedStyle(document.getElementById('panel')).display") == "none"
    page.wait_for_function("document.getElementById('world').clientWidth === window.innerWidth", timeout=WAIT_MS)
    assert page.evaluate("document.getElementById('world').clientWidth") > width
    page.click("#b-panel")
    assert page.evaluate("getComputedStyle(document.getElementById('panel')).display") != "none"
    assert page.evaluate("document.getElementById('world').clientWidth") == width
    page.context.close()


def test_the_3d_view_loads_under_the_pages_own_csp(drive, browser):
    """No bypass here: the module scripts and three.js come from 'self' as the policy allows."""
    wait_until(lambda: drive.session.owner is None, 10.0, "the previous tab to let go")
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    page = context.new_page()
    page.add_init_script(
        "window.__csp = [];"
        " document.addEventListener('securitypolicyviolation', (e) => window.__csp.push(e.violatedDirective));"
    )
    page.goto(drive.url)
    # polled from here: wait_for_function would evaluate with eval, which the policy forbids
    wait_until(
        lambda: page.evaluate("!!(window.singletrack.view3d && window.singletrack.telemetry)"), 60.0, "the 3D view"
    )
    assert page.evaluate("window.singletrack.view3dError || null") is None
    assert page.evaluate("window.__csp") == []
    context.close()


@pytest.fixture(scope="module")
def skidpad(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("view3d_skidpad")
    d = Drive(DriveConfig(port=0, track="skidpad", device_file=str(tmp / "devices.json"), server_args=SLEEP_ONLY))
    d.start()
    yield d
    d.close()


def test_driving_off_the_road_raises_the_warning(skidpad, browser):
    """Straight on from the skidpad's start the circle turns away: the server flags the car off
    the road and the HUD shows it, with the lap marked invalid."""
    page = open_page(skidpad, browser)
    assert page.evaluate("getComputedStyle(document.getElementById('hud-offtrack')).display") == "none"
    page.keyboard.down("ArrowUp")
    page.wait_for_function("window.singletrack.session.off_track === true", timeout=WAIT_MS)
    page.keyboard.up("ArrowUp")
    page.wait_for_function(
        "getComputedStyle(document.getElementById('hud-offtrack')).display !== 'none'"
        " && getComputedStyle(document.getElementById('hud-invalid')).display !== 'none'",
        timeout=WAIT_MS,
    )
    page.keyboard.down("ArrowDown")
    page.wait_for_function("Math.abs(window.singletrack.telemetry.vx_mps) < 0.05", timeout=WAIT_MS)
    page.keyboard.up("ArrowDown")
    assert page.errors == []
    page.context.close()


def test_the_lap_list_marks_invalid_laps(drive, browser):
    page = open_page(drive, browser)
    text = page.evaluate(
        """() => { const S = window.singletrack;
          S.session = { ...S.session, laps: [61.25, 58.5], laps_valid: [false, true] };
          S.drawStatus();
          return document.getElementById('lap-list').textContent; }"""
    )
    assert text == "1: 61.25 s (invalid)   2: 58.50 s"
    page.context.close()


def test_the_page_hooks_name_the_view_pause_off_track_and_frame_time(drive, browser):
    page = open_page(drive, browser)
    page.wait_for_function("window.singletrack.frameTimeMs !== null", timeout=WAIT_MS)
    hooks = page.evaluate(
        """() => { const S = window.singletrack;
          const first = S.view, unknown = S.setView("bogus"), ok = S.setView("driver");
          const after = [S.view, S.view3d.camera];
          S.setView("top");
          return { first, unknown, ok, after, top: S.view, frame: S.frameTimeMs,
                   paused: S.paused, offTrack: S.offTrack }; }"""
    )
    assert hooks["first"] == "chase" and hooks["unknown"] is False and hooks["ok"] is True
    assert hooks["after"] == ["driver", "driver"] and hooks["top"] == "top"
    assert hooks["frame"] > 0.0
    assert hooks["paused"] is False and hooks["offTrack"] is False  # a car parked on the road
    flagged = page.evaluate(
        """() => { const S = window.singletrack;
          S.session = { ...S.session, paused: true, off_track: true };
          return [S.paused, S.offTrack]; }"""
    )
    assert flagged == [True, True]
    page.context.close()
