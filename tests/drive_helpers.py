"""Shared by the drive tests: a tab's event stream opened as the page opens it."""

from __future__ import annotations

import json
import socket

#: An init script that caps the drive page's frames at 12 per second. Here the page's 3D view is
#: drawn in software (SwiftShader: the machine has no GPU), which at the display's 60 frames per
#: second keeps about one and a half cores busy for as long as a page is open. The browser tests
#: open the page this way, as a slow machine would draw it: the page sends its controls and
#: reads the telemetry on clocks of their own (drive.js), never per frame, and the 3D view's
#: tests judge frames the page renders when asked (``singletrack.view3d.probe``), so what they
#: check does not depend on the frame rate. (``benchmarks/drive_latency.py`` measures the page
#: at its full frame rate.)
FRAME_CAP_SCRIPT = """
(() => {
  const raf = window.requestAnimationFrame.bind(window);
  window.requestAnimationFrame = (draw) => {
    const asked = performance.now();
    return raf(function frame(now) {
      if (now - asked >= 80) draw(now); else raf(frame);
    });
  };
})();
"""


#: The device pixel ratio of the browser tests' pages (``new_context(device_scale_factor=...)``):
#: 0.5, as a browser at 50 % zoom reports it. The 3D view then fills a quarter of the pixels,
#: which is most of what SwiftShader costs per frame: one capped page 1.26 -> 0.94 cores, the
#: session tests 57 -> 46 core-s. The page's layout is in CSS pixels and the same at any ratio,
#: and these tests judge telemetry, inputs and the page's state, not pixels. The screenshot test
#: and the 3D view's tests, which judge pixels, keep a ratio of 1.
PAGE_SCALE = 0.5


def open_stream(drive, tab: str, timeout_s: float = 10.0):
    """Open ``tab``'s event stream with the session token; (socket, its file, the hello event)."""
    host, port = drive.http.server_address[:2]
    sock = socket.create_connection((host, port), timeout=timeout_s)
    sock.sendall(f"GET /api/stream?tab={tab}&token={drive.token} HTTP/1.1\r\nHost: {host}:{port}\r\n\r\n".encode())
    f = sock.makefile("rb")
    assert f.readline().split()[1] == b"200"
    while f.readline() not in (b"\r\n", b""):
        pass
    assert f.readline() == b"event: hello\n"
    return sock, f, json.loads(f.readline()[len("data: ") :])
