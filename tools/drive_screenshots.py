"""Screenshots of the three views of ``singletrack drive`` for docs/drive.md.

    python tools/drive_screenshots.py                 # docs/img/drive_{chase,driver,top}.png and drive.png
    python tools/drive_screenshots.py --out /tmp/shots --size 1920x1080 --track skidpad

Starts ``singletrack drive`` on a free port, opens the page in headless Chromium (Debian's
``chromium`` through Playwright, WebGL on SwiftShader), drives onto the handling circuit and
turns into its first corner, then saves one screenshot per camera (keys 1, 2, 3).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from singletrack.drive.app import Drive, DriveConfig  # noqa: E402

#: Chromium's software WebGL (no GPU needed): the same flags as the browser tests.
GL_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
VIEWS = {"chase": "Digit1", "driver": "Digit2", "top": "Digit3"}
TWO_FRAMES = "() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)))"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "img"), help="folder for drive_<view>.png")
    ap.add_argument("--size", default="1280x800", help="viewport WIDTHxHEIGHT in CSS pixels")
    ap.add_argument("--track", default="handling_circuit", help="a built-in track or a track file")
    args = ap.parse_args()
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        print(f"--size {args.size!r}: must be WIDTHxHEIGHT, e.g. 1280x800", file=sys.stderr)
        return 2
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        print("no chromium executable: apt-get install chromium", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    drive = Drive(DriveConfig(port=0, track=args.track))
    drive.start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=GL_ARGS, headless=True)
            # wait_for_function evaluates with eval, which the page's CSP forbids
            page = browser.new_page(viewport={"width": width, "height": height}, bypass_csp=True)
            page.goto(drive.url)
            page.wait_for_function(
                "window.singletrack.connected && window.singletrack.role === 'driver' && window.singletrack.view3d",
                timeout=120_000,
            )
            page.keyboard.down("ArrowUp")  # down the start straight
            page.wait_for_function("window.singletrack.telemetry.distance_m > 20", timeout=120_000)
            page.keyboard.up("ArrowUp")
            page.keyboard.down("ArrowDown")
            page.wait_for_function("Math.abs(window.singletrack.telemetry.vx_mps) < 0.05", timeout=120_000)
            page.keyboard.down("ArrowLeft")  # at rest, the wheel turned into the first corner (a left turn)
            page.wait_for_function("window.singletrack.inputs.steering_wheel > 0.3", timeout=120_000)
            for name, key in VIEWS.items():
                page.keyboard.press(key)
                page.evaluate(TWO_FRAMES)
                time.sleep(0.2)
                path = out / f"drive_{name}.png"
                page.screenshot(path=str(path))
                print(f"wrote {path}")
                if name == "chase":  # the page as it opens: README's picture
                    shutil.copyfile(path, out / "drive.png")
                    print(f"wrote {out / 'drive.png'}")
            page.keyboard.up("ArrowLeft")
            page.keyboard.up("ArrowDown")
            browser.close()
    finally:
        drive.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
