"""``singletrack drive`` end to end in headless Chromium (Debian's ``chromium``, driven by Playwright).

Headless Chromium never marks a page hidden, so the fail-safe is tested by closing the page,
by freezing it over the DevTools protocol and by letting its controls go stale. Waits poll
the telemetry with generous timeouts (a loaded 2-core machine), never fixed sleeps; speeds
are judged in sim time, which the server's clock keeps.
"""

import json

import numpy as np
import pytest

from drive_helpers import FRAME_CAP_SCRIPT, PAGE_SCALE
from extras_helpers import need, need_chromium
from realtime_helpers import SLEEP_ONLY
from realtime_helpers import wait_until as _wait_until
from singletrack.drive.app import Drive, DriveConfig
from singletrack.realtime import protocol as pr
from singletrack.realtime.replay import replay
from singletrack.signals import Y

sync_api = need("playwright.sync_api", "test")
CHROMIUM = need_chromium()

WAIT_MS = 30_000
G29 = "Logitech G29 Driving Force Racing Wheel (Vendor: 046d Product: c24f)"


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("drive")
    cfg = DriveConfig(port=0, log=str(tmp / "drive.csv"), device_file=str(tmp / "devices.json"), server_args=SLEEP_ONLY)
    d = Drive(cfg)
    d.start()
    d.log_path = tmp / "drive.csv"
    yield d
    d.close()


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], headless=True)
        yield b
        b.close()


def wait_until(pred, timeout_s=30.0, what="condition"):
    _wait_until(pred, timeout_s, what, poll_s=0.02)


def server_vx(drive):
    return float(drive.session.frame[Y.VX_MPS])


def at_rest_by_watchdog(drive):
    return abs(server_vx(drive)) < 0.01 and bool(drive.session.frame_flags & pr.FLAG_INPUT_LOST)


def tel(page, name):
    return page.evaluate(f"window.singletrack.telemetry.{name}")


def open_driver(drive, browser, init_script=None, frame_cap=True, scale=PAGE_SCALE):
    """A new tab that owns the car, the car reset to the start and at rest; its frames capped
    (drive_helpers.FRAME_CAP_SCRIPT) unless ``frame_cap`` is false; its device pixel ratio
    ``scale`` (drive_helpers.PAGE_SCALE)."""
    wait_until(lambda: drive.session.owner is None, 10.0, "the previous tab to let go")
    # Playwright's wait_for_function evaluates its string with eval, which the page's CSP forbids
    context = browser.new_context(viewport={"width": 1280, "height": 800}, device_scale_factor=scale, bypass_csp=True)
    if frame_cap:
        context.add_init_script(FRAME_CAP_SCRIPT)
    if init_script:
        context.add_init_script(init_script)
    page = context.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.errors = errors
    page.goto(drive.url)
    page.wait_for_function(
        "window.singletrack.connected && window.singletrack.role === 'driver' && window.singletrack.session"
        " && window.singletrack.session.controlled",
        timeout=WAIT_MS,
    )
    page.keyboard.down("Backspace")
    page.wait_for_function("window.singletrack.inputs.reset_button === 1", timeout=WAIT_MS)
    page.keyboard.up("Backspace")
    page.wait_for_function(
        "Math.abs(window.singletrack.telemetry.vx_mps) < 1e-6 && window.singletrack.telemetry.distance_m < 1e-6",
        timeout=WAIT_MS,
    )
    return page


def speed_up(page, vx_mps):
    page.keyboard.down("ArrowUp")
    page.wait_for_function(f"window.singletrack.telemetry.vx_mps > {vx_mps}", timeout=WAIT_MS)


def close(page):
    page.context.close()


def test_keys_drive_steer_and_brake(drive, browser):
    page = open_driver(drive, browser)
    t0 = tel(page, "time_s")
    speed_up(page, 5.0)
    assert tel(page, "time_s") - t0 <= 5.0  # Up held for at most 5 s of sim time gives > 5 m/s
    page.keyboard.down("ArrowLeft")
    page.wait_for_function("window.singletrack.telemetry.yaw_rate_dps > 1.0", timeout=WAIT_MS)
    assert tel(page, "steer_deg") > 0 and tel(page, "ay_mps2") > 0  # a left turn, ISO 8855
    page.keyboard.up("ArrowLeft")
    page.keyboard.up("ArrowUp")
    page.keyboard.down("ArrowDown")
    page.wait_for_function("Math.abs(window.singletrack.telemetry.vx_mps) < 0.01", timeout=WAIT_MS)
    assert page.evaluate("window.singletrack.inputs.brake_pedal") == 1.0
    page.keyboard.up("ArrowDown")
    assert page.errors == []
    close(page)


def test_closed_page_brings_the_car_to_rest(drive, browser):
    page = open_driver(drive, browser)
    speed_up(page, 4.0)
    close(page)  # with Up still held
    wait_until(lambda: at_rest_by_watchdog(drive), 30.0, "the car at rest under the watchdog")
    assert drive.session.owner is None


def test_frozen_page_brings_the_car_to_rest(drive, browser):
    # the page as it is, frames uncapped: on a loaded CI run the debugger's pause once did not
    # stop the capped page (its script mostly idle between frames) and its controls went on
    page = open_driver(drive, browser, frame_cap=False)
    speed_up(page, 4.0)
    cdp = page.context.new_cdp_session(page)
    cdp.send("Page.setWebLifecycleState", {"state": "frozen"})
    # Headless Chromium (156) does not freeze a page it shows, so the page's script is also
    # stopped with the debugger: no timer, frame or event of the page runs until it resumes.
    cdp.send("Debugger.enable")
    cdp.send("Debugger.pause")
    wait_until(lambda: at_rest_by_watchdog(drive), 30.0, "the car at rest under the watchdog")
    assert drive.session.owner is not None  # the tab still holds the car, it just sends nothing
    cdp.send("Debugger.resume")
    cdp.send("Page.setWebLifecycleState", {"state": "active"})
    wait_until(lambda: drive.session.forwarding, 10.0, "control back after the page thaws")
    close(page)


def test_unfocused_page_brings_the_car_to_rest(drive, browser):
    page = open_driver(drive, browser)
    speed_up(page, 4.0)
    page.evaluate("window.dispatchEvent(new Event('blur'))")  # what a click into another window does
    wait_until(lambda: at_rest_by_watchdog(drive), 30.0, "the car at rest under the watchdog")
    assert page.evaluate("window.singletrack.session.input_lost")
    page.evaluate("window.dispatchEvent(new Event('focus'))")
    wait_until(lambda: drive.session.forwarding, 10.0, "control back with the focus")
    close(page)


def test_stale_controls_bring_the_car_to_rest(drive, browser):
    page = open_driver(drive, browser)
    speed_up(page, 4.0)
    page.route("**/api/controls", lambda route: route.abort())  # the page runs, its controls get lost
    wait_until(lambda: at_rest_by_watchdog(drive), 30.0, "the car at rest under the watchdog")
    page.wait_for_function("window.singletrack.session.input_lost === true", timeout=WAIT_MS)
    assert page.evaluate("window.singletrack.connected")
    page.unroute("**/api/controls")
    page.wait_for_function("window.singletrack.telemetry.vx_mps > 0.5", timeout=WAIT_MS)  # Up still held
    close(page)


def wheel_stub(device_id, axes):
    return (
        "window.__wheel = { id: " + json.dumps(device_id) + ', index: 0, mapping: "", connected: true, timestamp: 0,'
        " axes: " + json.dumps(axes) + ","
        " buttons: Array.from({length: 25}, () => ({pressed: false, touched: false, value: 0}))};"
        " navigator.getGamepads = () => [window.__wheel, null, null, null];"
    )


WHEEL_STUB = wheel_stub(G29, [0, 1, 1, 1, 0, 0])


def test_stubbed_wheel_drives(drive, browser):
    page = open_driver(drive, browser, WHEEL_STUB)
    page.evaluate("window.__wheel.axes[2] = -1")  # throttle floored (the pedal axis is inverted)
    page.wait_for_function("window.singletrack.telemetry.vx_mps > 4", timeout=WAIT_MS)
    assert page.evaluate("window.singletrack.inputs.throttle_pedal") == 1.0
    devices = page.evaluate("window.singletrack.session.devices")
    assert devices[0]["profile"] == "logitech_wheel_linux" and devices[0]["id"] == G29
    page.evaluate("window.__wheel.axes[0] = -0.3")  # wheel turned left
    page.wait_for_function("window.singletrack.telemetry.yaw_rate_dps > 1.0", timeout=WAIT_MS)
    assert page.evaluate("window.singletrack.inputs.steering_wheel") == pytest.approx(0.3)
    page.evaluate("window.__wheel.axes[0] = 0; window.__wheel.axes[2] = 1; window.__wheel.axes[3] = -1")  # brake
    page.wait_for_function("Math.abs(window.singletrack.telemetry.vx_mps) < 0.01", timeout=WAIT_MS)
    close(page)


def test_calibration_dialog_finds_a_wheels_axes(drive, browser):
    """A wheel whose throttle is on axis 4 (not where the generic profile looks), calibrated in the page."""
    wheel = "Acme Racing Wheel (Vendor: 1234 Product: 0001)"
    page = open_driver(drive, browser, wheel_stub(wheel, [0.0, 0.0, 0.0, 1.0, 1.0]))
    page.click("#b-devices")
    page.click(".device .cal")
    steps = [
        ({3: 1.0, 4: 1.0}, "#calib-next"),  # rest: brake (3) and throttle (4) released at +1
        ({4: -1.0}, "#calib-next"),  # throttle floored
        ({4: 1.0, 3: -1.0}, "#calib-next"),  # brake floored
        ({3: 1.0}, "#calib-skip"),  # no clutch
        ({0: -0.9}, "#calib-next"),  # full left
        ({0: 0.95}, "#calib-next"),  # full right
    ]
    for axes, button in steps:
        page.evaluate("".join(f"window.__wheel.axes[{i}] = {v};" for i, v in axes.items()))
        page.click(button)
    page.wait_for_function("document.getElementById('device-msg').textContent.startsWith('Saved')", timeout=WAIT_MS)
    cal = drive.session.store.calibrations[wheel]
    assert (cal.throttle.index, cal.throttle.rest, cal.throttle.full) == (4, 1.0, -1.0)
    assert (cal.brake.index, cal.steering.left, cal.steering.right) == (3, -0.9, 0.95)
    assert cal.clutch is None
    page.click("[data-close=devices]")
    page.evaluate("window.__wheel.axes[0] = 0; window.__wheel.axes[4] = -1")  # centred, throttle floored
    page.wait_for_function("window.singletrack.telemetry.vx_mps > 3", timeout=WAIT_MS)
    assert page.evaluate("window.singletrack.session.devices[0].calibrated")
    page.evaluate("window.__wheel.axes[4] = 1; window.__wheel.axes[3] = -1")
    page.wait_for_function("Math.abs(window.singletrack.telemetry.vx_mps) < 0.01", timeout=WAIT_MS)
    close(page)


def test_second_tab_is_told_the_car_is_driven(drive, browser):
    page = open_driver(drive, browser)
    other = page.context.new_page()
    other.goto(drive.url)
    other.wait_for_function("window.singletrack.role === 'spectator'", timeout=WAIT_MS)
    assert other.is_visible("#taken") and "Already driven" in other.inner_text("#taken")
    other.keyboard.down("ArrowUp")
    other.wait_for_function("window.singletrack.frames > 5", timeout=WAIT_MS)  # it watches the car
    assert page.evaluate("window.singletrack.role") == "driver"
    assert drive.session.snapshot is not None and "ArrowUp" not in drive.session.snapshot.keys
    other.keyboard.up("ArrowUp")
    close(page)


def test_screenshot_shows_gauges_and_car(drive, browser, tmp_path):
    page = open_driver(drive, browser, scale=1.0)  # its checks are in the screenshot's pixels
    page.keyboard.press("Digit3")  # the top-down view (the page opens on the chase camera)
    speed_up(page, 8.0)
    page.keyboard.down("ArrowLeft")
    page.wait_for_function("window.singletrack.telemetry.yaw_rate_dps > 3", timeout=WAIT_MS)
    page.wait_for_function("window.singletrack.fps > 5", timeout=WAIT_MS)
    shot = tmp_path / "drive.png"
    page.screenshot(path=str(shot))
    page.keyboard.up("ArrowLeft")
    page.keyboard.up("ArrowUp")
    import matplotlib.image as mpimg

    img = (mpimg.imread(str(shot))[:, :, :3] * 255).round().astype(int)
    assert img.shape[:2] == (800, 1280)
    world = img[:, :850]
    # the car's body colour (rgba(25,118,210,.88) over the road) near the chase camera's focus
    body = (np.abs(world[:, :, 0] - 28) < 20) & (np.abs(world[:, :, 1] - 111) < 20) & (world[:, :, 2] > 170)
    ys, xs = np.nonzero(body)
    assert len(ys) > 200
    assert abs(np.median(xs) - 425) < 60 and abs(np.median(ys) - 0.62 * 800) < 60
    gauges = img[:260, 850:]
    needle = (gauges[:, :, 0] > 230) & (gauges[:, :, 1] < 110) & (gauges[:, :, 2] < 110)  # the red needles
    assert needle.sum() > 100
    close(page)


def test_zz_log_of_the_drive_replays_bit_for_bit(drive):
    drive.close()
    report = replay(drive.log_path)
    assert report.rows > 5000
    assert report.identical, report.first_mismatch
