"""singletrack drive: key press -> telemetry latency and the page's frame rate in headless Chromium.

    python benchmarks/drive_latency.py              # 40 presses, about 30 s
    python benchmarks/drive_latency.py --presses 100
    python benchmarks/drive_latency.py --gpu        # Chromium's own GL (a machine with a GPU)
    python benchmarks/drive_latency.py --screenshot docs/img/drive.png

Starts ``singletrack drive`` (the realtime server child and the web process) on a free
port, opens the page in headless Chromium (Debian's ``chromium``, through Playwright) and,
per press, measures in the page from the ``keydown`` event's time stamp to the first
output frame whose ``steer_deg`` shows the steering (Left arrow; the first output after
the input datagram has it). The path measured: key event -> POST of the snapshot ->
mapping in Python -> input datagram -> the server's next 1 ms tick -> output datagram
-> Server-Sent Event -> the page's ``singletrack.telemetry``. Also prints the page's
``requestAnimationFrame`` rate and the 3D view's frame time per camera, measured in the page
with ``performance.now()`` around three.js's ``render`` of one frame: the call alone (what the
main thread spends), and with ``gl.finish()`` inside the timing (the GPU's part too; on a
machine without a GPU Chromium draws WebGL with SwiftShader on the CPU). Figures print;
nothing is asserted.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from singletrack.drive.app import Drive, DriveConfig  # noqa: E402

#: Chromium's software WebGL where there is no GPU (as the browser tests and tools/drive_screenshots.py).
GL_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]

MEASURE_JS = """
() => {
  window.__lat = null;
  let t0 = null;
  const onKey = (e) => { if (e.code === "ArrowLeft" && t0 === null) t0 = e.timeStamp; };
  const onFrame = () => {
    const t = window.singletrack.telemetry;
    if (t0 !== null && t.steer_deg > 1e-6) {
      window.removeEventListener("keydown", onKey, true);
      window.removeEventListener("singletrack-frame", onFrame);
      window.__lat = performance.now() - t0;
    }
  };
  window.addEventListener("keydown", onKey, true);
  window.addEventListener("singletrack-frame", onFrame);
}
"""


def percentile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    k = (len(xs) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presses", type=int, default=40)
    ap.add_argument("--screenshot", help="also save a screenshot of the page while cornering")
    ap.add_argument("--frames", type=int, default=40, help="3D frames timed per camera and mode")
    ap.add_argument("--gpu", action="store_true", help="let Chromium pick its GL (a machine with a GPU)")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        print("no chromium executable: apt-get install chromium", file=sys.stderr)
        return 2
    drive = Drive(DriveConfig(port=0))
    drive.start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=chromium, args=["--no-sandbox"] if args.gpu else GL_ARGS, headless=True
            )
            # wait_for_function evaluates with eval, which the page's CSP forbids
            page = browser.new_page(viewport={"width": 1280, "height": 800}, bypass_csp=True)
            page.goto(drive.url)
            page.wait_for_function(
                "window.singletrack.connected && window.singletrack.role === 'driver'", timeout=60_000
            )
            time.sleep(1.5)
            fps = [page.evaluate("window.singletrack.fps")]
            lat = []
            for _ in range(args.presses):
                page.wait_for_function("Math.abs(window.singletrack.telemetry.steer_deg) < 1e-9", timeout=10_000)
                page.evaluate(MEASURE_JS)
                page.keyboard.down("ArrowLeft")
                page.wait_for_function("window.__lat !== null", timeout=10_000)
                lat.append(float(page.evaluate("window.__lat")))
                page.keyboard.up("ArrowLeft")
                fps.append(page.evaluate("window.singletrack.fps"))
            page.wait_for_function("window.singletrack.view3d", timeout=60_000)
            renderer = page.evaluate(
                "(() => { const gl = window.singletrack.view3d.renderer.getContext();"
                " const e = gl.getExtension('WEBGL_debug_renderer_info');"
                " return e ? gl.getParameter(e.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER); })()"
            )
            frame_ms = {}
            for camera in ("chase", "driver", "top"):
                for finish in (False, True):
                    page.evaluate(
                        "([c, f]) => { const v = window.singletrack.view3d; v.camera = c; v.finish = f; }",
                        [camera, finish],
                    )
                    page.wait_for_function(
                        f"window.singletrack.view3d.frameTimes().n >= {args.frames}", timeout=600_000, polling=200
                    )
                    frame_ms[camera, finish] = page.evaluate("window.singletrack.view3d.frameTimes()")
            page.evaluate("(() => { const v = window.singletrack.view3d; v.finish = false; v.camera = 'chase'; })()")
            if args.screenshot:
                page.keyboard.down("ArrowUp")
                page.wait_for_function("window.singletrack.telemetry.vx_mps > 15", timeout=60_000)
                page.keyboard.up("ArrowUp")  # a lift-off turn-in: the tyres squeal, the car stays pointing on
                page.keyboard.down("ArrowRight")  # the circuit's first corner turns right
                page.wait_for_function("window.singletrack.telemetry.yaw_rate_dps < -8", timeout=60_000)
                time.sleep(0.4)
                page.screenshot(path=args.screenshot)
                print(f"wrote {args.screenshot}")
            browser.close()
    finally:
        drive.close()
    print(
        f"key press -> telemetry, {len(lat)} presses: p50 {percentile(lat, 0.5):.1f} ms, "
        f"p95 {percentile(lat, 0.95):.1f} ms, min {min(lat):.1f} ms, max {max(lat):.1f} ms"
    )
    print(
        f"page frame rate (requestAnimationFrame, headless Chromium): median {statistics.median(fps):.1f} fps, "
        f"min {min(fps):.1f} fps"
    )
    print(f"3D view frame time, {args.frames} frames per camera, WebGL on {renderer}:")
    for (camera, finish), ft in frame_ms.items():
        what = "render + gl.finish" if finish else "render call      "
        print(f"  {camera:6s} {what}: p50 {ft['p50_ms']:.1f} ms, p95 {ft['p95_ms']:.1f} ms, max {ft['max_ms']:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
