"""Record a drive with the real-time server, then read its log.

Starts ``singletrack serve --clock external --log drive.csv`` (lockstep: one step per
datagram), plays the built-in ``reverse`` scenario to it with ``singletrack cockpit``, stops the
server, and reads the log: its meta line, and the output columns as a ``Result``
(``singletrack.plots.load_run`` reads run CSVs and server logs alike;
``singletrack plot drive.csv`` draws the figures from it).

    python examples/read_log.py [FOLDER]
"""

import json
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from singletrack.plots import load_run

folder = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="singletrack-log-"))
folder.mkdir(parents=True, exist_ok=True)
log = folder / "drive.csv"
cli = [sys.executable, "-m", "singletrack.cli"]

server = subprocess.Popen(
    [*cli, "serve", "--clock", "external", "--listen", "127.0.0.1:0", "--log", str(log), "--quiet"],
    stdout=subprocess.PIPE,
    text=True,
)
try:
    first = server.stdout.readline()  # "singletrack serve: listening on HOST:PORT (...)"
    address = first.split("listening on ")[1].split()[0]
    subprocess.run([*cli, "cockpit", "reverse", "--server", address, "--out", str(folder)], check=True, timeout=300)
finally:
    server.send_signal(signal.SIGTERM)  # the server writes its summary and closes the log
    server.wait(timeout=60)

meta = next(json.loads(line[len("# meta ") :]) for line in log.open() if line.startswith("# meta "))
drive = load_run(log)
print(f"{log}: {len(drive)} rows, vehicle {meta['vehicle']}, variant {meta['variant']}, dt {meta['dt_s']} s")
print(f"lowest speed {drive['vx_mps'].min():.2f} m/s (reverse), final speed {drive['vx_mps'][-1]:.2f} m/s")
assert drive["vx_mps"].min() < -1.0 and drive["vx_mps"][-1] == 0.0
