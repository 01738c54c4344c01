"""Each script in examples/ runs to the end (each checks its own result with an assert)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


#: Arguments per example: a log to write, and a short CEM budget whose figure goes to the
#: temporary folder, not over the documentation's (the 15-iteration run draws that one).
EXAMPLE_ARGS = {
    "read_log": ["TMP/log"],
    "gym_cem": [
        "--iterations",
        "2",
        "--population",
        "6",
        "--elite",
        "2",
        "--episodes",
        "1",
        "--eval-seeds",
        "2",
        "--max-episode-steps",
        "300",
        "--figure",
        "TMP/curve.png",
    ],
}


def test_there_are_examples():
    assert {p.stem for p in EXAMPLES} >= {"drive_off_and_shift", "custom_vehicle", "sweep", "read_log"}


@pytest.mark.slow
@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script, tmp_path, warm_start):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["MPLBACKEND"] = "Agg"
    args = [sys.executable, str(script), *EXAMPLE_ARGS.get(script.stem, [])]
    args = [str(tmp_path / a[4:]) if a.startswith("TMP/") else a for a in args]
    if script.stem == "ros2_listen":  # DDS only in a private network namespace, with the bridge beside it
        bridge = f"{sys.executable} -m singletrack.cli ros2 --duration 4"
        listen = " ".join(args) + " --count 5"
        inside = f"ip link set lo up; ip link set lo multicast on; {bridge} & {listen}; s=$?; wait; exit $s"
        args = ["unshare", "--net", "sh", "-c", inside]
    else:
        args, env = warm_start.command(args), warm_start.environment(env)
    r = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    assert r.stdout.strip(), "an example prints what it found"
    if script.stem == "gym_cem":
        assert (tmp_path / "curve.png").stat().st_size > 1000
