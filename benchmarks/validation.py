"""Time the validation battery (full and --quick), the figures included.

Run: python benchmarks/validation.py [--cold]
--cold compiles into an empty numba cache first (a fresh install's first run).
The issue asks for the full battery in under 2 minutes on 2 cores.
"""

import os
import subprocess
import sys
import tempfile
import time

if "--cold" in sys.argv:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        args = [sys.executable, "-m", "singletrack.cli", "validate", "--out"]
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            rc = subprocess.run(args + [out], env=env, check=False, stdout=subprocess.DEVNULL).returncode
            print(f"full battery, cold numba cache: {time.perf_counter() - t0:.1f} s (exit status {rc})")
    sys.exit(0)

from singletrack.validation import run_battery  # noqa: E402
from singletrack.validation.report import write_report  # noqa: E402

run_battery(quick=True, only=("coast_down",))  # compile outside the timing
for quick in (True, False):
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        checks = run_battery(quick=quick)
        t1 = time.perf_counter()
        write_report(checks, out, {"benchmark": "yes"})
        t2 = time.perf_counter()
    n = sum(len(c.metrics) for c in checks)
    print(
        f"{'quick' if quick else 'full '} battery: {len(checks)} checks, {n} metrics, runs {t1 - t0:.1f} s, "
        f"report with figures {t2 - t1:.1f} s, total {t2 - t0:.1f} s"
    )
