"""Inputs that used to end in a traceback now end in one line naming the file or limit."""

import subprocess
import sys
from pathlib import Path

import pytest

import singletrack as st
from singletrack.cli import main
from singletrack.errors import ParameterError, ScenarioError

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = (ROOT / "src" / "singletrack" / "data" / "vehicles" / "bmw_e90_320i.toml").read_text(encoding="utf-8")


def _one_line(capsys, *needles):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], err[0]
    return err[0]


def test_deeply_nested_arrays_in_a_scenario(tmp_path, capsys):
    p = tmp_path / "deep.toml"
    p.write_text('name = "deep"\nduration_s = 1.0\n[inputs]\nthrottle_pedal = ' + "[" * 1000 + "]" * 1000 + "\n")
    assert main(["run", str(p), "--out", str(tmp_path), "--quiet"]) == 2
    _one_line(capsys, str(p), "nested")


def test_deeply_nested_arrays_in_a_vehicle(tmp_path):
    p = tmp_path / "deep_car.toml"
    p.write_text(VEHICLE + "\nx = " + "[" * 1000 + "]" * 1000 + "\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="nested"):
        st.load_vehicle(p)


@pytest.mark.parametrize("duration,dt", [(1e6, None), (3600.0, 1e-5)])
def test_a_run_too_big_for_memory_is_refused_before_allocating(tmp_path, capsys, duration, dt):
    p = tmp_path / "long.toml"
    p.write_text(f'name = "long"\nduration_s = {duration}\n' + (f"dt_s = {dt}\n" if dt else ""))
    assert main(["run", str(p), "--out", str(tmp_path), "--quiet"]) == 2
    line = _one_line(capsys, "GiB", "Simulator")
    assert "duration_s" in line


def test_api_run_too_big_names_the_limit():
    from singletrack.scenario import scenario_from_dict

    sc = scenario_from_dict({"name": "long", "duration_s": 1e6})
    with pytest.raises(ScenarioError, match="GiB"):
        st.simulate(sc)


def test_utf8_bom_is_accepted(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + b'name = "bom"\nduration_s = 0.01\n')
    assert st.load_scenario(p).name == "bom"
    v = tmp_path / "bom_car.toml"
    v.write_bytes(b"\xef\xbb\xbf" + VEHICLE.encode("utf-8"))
    assert st.load_vehicle(v).name


def test_invalid_utf8_names_the_file(tmp_path, capsys):
    p = tmp_path / "latin1.toml"
    p.write_bytes('name = "caf\u00e9"\nduration_s = 1.0\n'.encode("latin-1"))
    assert main(["run", str(p), "--out", str(tmp_path), "--quiet"]) == 2
    _one_line(capsys, str(p), "UTF-8")
    v = tmp_path / "latin1_car.toml"
    v.write_bytes(VEHICLE.encode("utf-8") + "\n# caf\u00e9\n".encode("latin-1"))
    with pytest.raises(ParameterError, match="UTF-8") as err:
        st.load_vehicle(v)
    assert str(v) in str(err.value)


def test_serve_parquet_log_without_pyarrow_is_one_line(tmp_path):
    code = (
        "import sys; sys.modules['pyarrow'] = None; from singletrack.cli import main; "
        f"sys.exit(main(['serve', '--listen', '127.0.0.1:0', '--log', r'{tmp_path / 'x.parquet'}', "
        "'--duration', '0.01', '--quiet']))"
    )
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin", "HOME": str(Path.home())},
    )
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "pyarrow" in lines[0] and "Traceback" not in r.stderr


def test_sweep_file_with_bad_encoding(tmp_path):
    from singletrack.batch import load_sweep

    p = tmp_path / "s.toml"
    p.write_bytes(b'scenario = "test1"\n# \xff\xfe\n[grid]\n"body.mass_kg" = [1400.0]\n')
    with pytest.raises(ScenarioError, match="UTF-8"):
        load_sweep(p)
