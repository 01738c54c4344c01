"""The command line: run/scenarios/vehicle, files written, bad input -> exit 2 and one line."""

import subprocess
import sys

import numpy as np
import pytest

from singletrack.cli import main
from singletrack.scenario import builtin_scenario_names
from singletrack.signals import OUTPUT_NAMES


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "singletrack.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_run_test1_writes_every_column_and_figures(tmp_path):
    assert main(["run", "test1", "--plot", "--out", str(tmp_path), "--quiet"]) == 0
    csv = tmp_path / "test1.csv"
    header = csv.open().readline().strip().split(",")
    assert header == list(OUTPUT_NAMES)
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (100001, len(OUTPUT_NAMES))
    assert np.all(np.isfinite(data))
    np.testing.assert_allclose(data[:, 0], np.arange(100001) * 0.001, rtol=0, atol=1e-9)
    for fig in (
        "speeds",
        "accelerations",
        "yaw_rate",
        "engine",
        "brake_force",
        "tyre_forces",
        "slip_angles",
        "aligning_torques",
        "path",
    ):
        png = tmp_path / f"test1_{fig}.png"
        assert png.stat().st_size > 10_000, png


def test_run_with_dt_and_variant(tmp_path):
    assert main(["run", "stop_and_go", "--dt", "0.01", "--variant", "thesis", "--out", str(tmp_path), "--quiet"]) == 0
    data = np.loadtxt(tmp_path / "stop_and_go.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 3001


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "no_such_scenario"], "no_such_scenario"),
        (["run", "test1", "--dt", "-1"], "--dt"),
        (["run", "test1", "--vehicle", "nowhere.toml"], "nowhere.toml"),
        (["run", "test1", "--variant", "fast"], "--variant"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, needle):
    r = _cli(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert needle in lines[0]
    assert "Traceback" not in r.stderr


def test_bad_scenario_file_names_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\nduration_s = 5.0\n[inputs]\nthrottle_pedal = [[0, 0], [2, 1.5]]\n')
    r = _cli("run", str(bad), "--out", str(tmp_path))
    assert r.returncode == 2
    assert "inputs.throttle_pedal[1]" in r.stderr and "1.5" in r.stderr
    broken = tmp_path / "broken.toml"
    broken.write_text('name = "x"\nduration_s = \n')
    r = _cli("run", str(broken))
    assert r.returncode == 2 and "broken.toml" in r.stderr and "line 2" in r.stderr


def test_bad_vehicle_file_lists_every_problem(tmp_path):
    from singletrack.files import builtin_text

    src = builtin_text("vehicles", "bmw_e90_320i")
    src = src.replace("mass_kg = 1400.0", "mass_kg = -3").replace("efficiency = 0.90", "efficiency = 7")
    path = tmp_path / "car.toml"
    path.write_text(src)
    r = _cli("vehicle", str(path))
    assert r.returncode == 2
    assert "body.mass_kg" in r.stderr and "gearbox.efficiency" in r.stderr and "2 problems" in r.stderr


def test_scenarios_lists_the_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("test1", "test2", "test3", "stop_and_go", "reverse", "parking"):
        assert name in out
    assert set(builtin_scenario_names()) >= {"test1", "test2", "test3", "stop_and_go", "reverse", "parking"}


def test_vehicle_prints_derived_quantities(capsys):
    assert main(["vehicle"]) == 0
    out = capsys.readouterr().out
    # report's worked example of the geometric calculator (docs/reference/equations.md#gearbox)
    for r in ("4.5715", "3.26536", "2.3324", "1.666", "1.19"):
        assert r in out
    # static loads m g b/L = 1400 * 9.81 * 1.38 / 2.76 = 6867 N
    assert "6867.0 N" in out
    assert "deg/g" in out and "km/h" in out


@pytest.mark.parametrize("args, status", [(["scenarios"], 0), (["run", "no_such_scenario"], 2)])
def test_the_command_exits_with_mains_status_and_its_objects_frozen(args, status):
    """``singletrack`` (``cli.run``) freezes the objects before the interpreter's exit, whose last
    garbage collection would otherwise walk all of numba's."""
    code = (
        "import atexit, gc, sys\n"
        "atexit.register(lambda: print('frozen', gc.get_freeze_count() > 0))\n"
        f"sys.argv = ['singletrack', *{args!r}]\n"
        "from singletrack.cli import run\n"
        "run()\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == status, r.stderr
    assert r.stdout.splitlines()[-1] == "frozen True"
