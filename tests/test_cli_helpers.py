"""The helpful command line: scenario templates, plots from CSVs, --duration, compile note and
an even progress bar, early errors of validate, the cockpit's refusal, short exact CSV numbers."""

import math
import socket
import struct
import tomllib

import numpy as np
import pytest

import singletrack
from singletrack import simulation
from singletrack.cli import main
from singletrack.realtime.cockpit import CockpitError, Link
from singletrack.results import Result, format_rows
from singletrack.scenario import builtin_scenario_names, load_scenario, scenario_from_dict
from singletrack.signals import OUTPUT_NAMES

SHORT = {
    "name": "short",
    "duration_s": 0.5,
    "inputs": {"manual_gear_stick": 1, "throttle_pedal": 0.3, "clutch_pedal": [[0, 1], [0.2, 0]]},
}


def _one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("name", builtin_scenario_names())
def test_scenario_show_prints_the_built_in_file(name, capsys, tmp_path):
    assert main(["scenario", "show", name]) == 0
    text = capsys.readouterr().out
    copy = tmp_path / f"{name}.toml"
    copy.write_text(text)
    mine, builtin = load_scenario(str(copy)), load_scenario(name)
    assert (mine.name, mine.duration_s, mine.inputs, mine.initial, mine.path) == (
        builtin.name,
        builtin.duration_s,
        builtin.inputs,
        builtin.initial,
        builtin.path,
    )
    assert tomllib.loads(text)["name"] == name


def test_scenario_show_renames_the_template(capsys, tmp_path):
    assert main(["scenario", "show", "test2", "--name", "my_drive"]) == 0
    copy = tmp_path / "x.toml"
    copy.write_text(capsys.readouterr().out)
    mine, builtin = load_scenario(str(copy)), load_scenario("test2")
    assert mine.name == "my_drive" and mine.inputs == builtin.inputs
    assert main(["scenario", "show", "test2", "--name", "a b"]) == 2


def test_scenario_show_of_an_unknown_name_lists_the_built_in_ones(capsys):
    assert main(["scenario", "show", "test9"]) == 2
    line = _one_error_line(capsys)
    assert "test9" in line and "test1" in line and "parking" in line


def test_run_duration_overrides_the_scenario(tmp_path):
    assert main(["run", "stop_and_go", "--duration", "0.25", "--out", str(tmp_path), "--quiet"]) == 0
    data = np.loadtxt(tmp_path / "stop_and_go.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 251 and data[-1, 0] == pytest.approx(0.25)


def test_run_duration_must_be_a_whole_number_of_steps(tmp_path, capsys):
    assert main(["run", "stop_and_go", "--duration", "0.0005", "--out", str(tmp_path), "--quiet"]) == 2
    assert "whole number of steps" in _one_error_line(capsys)


def test_plot_draws_a_csv_and_a_comparison(tmp_path, capsys):
    a = singletrack.simulate(scenario_from_dict(SHORT))
    b = singletrack.simulate(scenario_from_dict(SHORT), variant="thesis")
    a.to_csv(tmp_path / "a" / "short.csv")
    b.to_csv(tmp_path / "b" / "short.csv")
    out = tmp_path / "figs"
    assert (
        main(
            [
                "plot",
                str(tmp_path / "a" / "short.csv"),
                "--compare",
                str(tmp_path / "b" / "short.csv"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    names = sorted(p.name for p in out.glob("*.png"))
    assert "short_slip_angles.png" in names and "short_overview.png" in names and len(names) == 10
    assert all((out / n).stat().st_size > 10_000 for n in names)


def test_plot_reads_a_server_log_layout(tmp_path):
    run = singletrack.simulate(scenario_from_dict(SHORT))
    log = tmp_path / "drive.csv"
    lines = ["# singletrack realtime log 1", '# meta {"dt_s": 0.001}', "wall_s,seq,flags," + ",".join(OUTPUT_NAMES)]
    for k in range(len(run)):
        lines.append(f"{k * 0.001!r},{k},0," + ",".join(repr(float(v)) for v in run.data[k]))
    log.write_text("\n".join(lines) + "\n")
    from singletrack.plots import load_run

    back = load_run(log)
    assert np.array_equal(back.data, run.data)


def test_plot_of_a_file_that_is_not_a_run_says_so(tmp_path, capsys):
    bad = tmp_path / "x.csv"
    bad.write_text("a,b\n1,2\n")
    assert main(["plot", str(bad)]) == 2
    assert "not a singletrack run" in _one_error_line(capsys)


def test_first_run_says_it_is_compiling(monkeypatch, tmp_path, capsys):
    import singletrack._jit as jit

    monkeypatch.setattr(jit, "_NOTICED", set())  # the notice is said once per process
    monkeypatch.setattr(jit, "is_cached", lambda name: False)
    assert main(["run", "stop_and_go", "--duration", "0.1", "--out", str(tmp_path)]) == 0
    assert "compiling the model" in capsys.readouterr().err
    monkeypatch.setattr(jit, "is_cached", lambda name: True)
    assert main(["run", "stop_and_go", "--duration", "0.1", "--out", str(tmp_path)]) == 0
    assert "compiling" not in capsys.readouterr().err


def test_is_cached_is_false_in_an_empty_cache(monkeypatch, tmp_path):
    import singletrack._jit as jit

    if not jit.JIT_ENABLED:  # plain Python: nothing to compile, so nothing to wait for
        assert jit.is_cached("run_loop_path")
        return
    monkeypatch.setattr(jit, "CACHE_FOLDER", tmp_path)
    assert not jit.is_cached("run_loop_path")
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "simulation.run_loop_path-93.py311.nbi").write_bytes(b"")
    assert jit.is_cached("run_loop_path")


def test_progress_moves_in_even_steps_and_gives_the_same_rows():
    run = simulation.PreparedRun("stop_and_go")
    seen = []
    with_bar = run.run(progress=lambda done, total: seen.append(done))
    assert seen[0] == 1 and seen[-1] == run.n_rows
    steps = np.diff(seen[1:])
    assert len(seen) > 10 and np.all(steps[:-1] == max(1000, run.n_rows // 100))  # even steps after the first row
    assert np.array_equal(with_bar.data, run.run().data)


def test_validate_only_lists_the_names(capsys, tmp_path):
    assert main(["validate", "--only", "coastdown", "--out", str(tmp_path)]) == 2
    line = _one_error_line(capsys)
    from singletrack.validation.checks import ALL_CHECKS

    for fn in ALL_CHECKS:
        assert fn.__name__.removeprefix("check_") in line


def test_validate_help_names_every_check(capsys):
    with pytest.raises(SystemExit):
        main(["validate", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    from singletrack.validation.checks import ALL_CHECKS

    for fn in ALL_CHECKS:
        assert fn.__name__.removeprefix("check_") in out


def test_validate_out_that_is_a_file_fails_before_running(capsys, tmp_path, monkeypatch):
    import singletrack.validation as validation

    monkeypatch.setattr(validation, "run_battery", lambda *a, **k: pytest.fail("ran the battery"))
    target = tmp_path / "report"
    target.write_text("")
    assert main(["validate", "--out", str(target)]) == 2
    assert "is a file" in _one_error_line(capsys)


def test_cockpit_stops_at_the_first_refusal():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    link = Link(("127.0.0.1", port), timeout_s=0.2, retries=50)
    try:
        with pytest.raises(CockpitError, match="connection refused"):
            for _ in range(3):  # the refusal arrives for a datagram already sent: at the latest on the next one
                link.request(b"x" * 24, kind=1, seq=1, retries=0)
        assert link.resends <= 2  # without the early stop this is 50 per request
    finally:
        link.close()


def test_csv_numbers_are_short_and_exact():
    values = np.array([[0.0, -0.0, 1.0, -3.0, 0.1, 1 / 3, 1e-300, -2.5e17, 6867.0, 750.0000000000001]])
    text = format_rows(values).strip()
    fields = text.split(",")
    assert fields[:4] == ["0", "0", "1", "-3"] and fields[8] == "6867"
    for f, v in zip(fields, values[0], strict=True):
        assert struct.pack("<d", float(f)) == struct.pack("<d", v + 0.0)  # bit for bit (no -0)
        assert len(f) <= len(repr(v))
    rows = np.array([[10.0, 0.05, 1e16, 100.0], [-0.0, 2.0e-5, 1.0e22, 3.0]])  # a row ends in a whole number
    assert format_rows(rows) == "10,0.05,1e+16,100\n0,2e-05,1e+22,3\n"


def test_csv_round_trips_a_whole_run(tmp_path):
    run = singletrack.simulate(scenario_from_dict(SHORT))
    path = run.to_csv(tmp_path / "r.csv")
    back = Result.from_csv(path)
    assert np.array_equal(back.data, run.data)
    assert "-0," not in path.read_text() and ".0," not in path.read_text()
    assert not any(math.copysign(1.0, v) < 0 for v in back.data.ravel() if v == 0.0)


@pytest.mark.parametrize("text", ["", "# only a comment\n\n"])
def test_an_empty_vehicle_file_says_it_is_empty(tmp_path, capsys, text):
    empty = tmp_path / "car.toml"
    empty.write_text(text)
    assert main(["vehicle", str(empty)]) == 2
    line = _one_error_line(capsys)
    assert "the file is empty" in line and "problems" not in line


def test_outputs_convert_to_a_plain_dict_for_json():
    import json

    out = singletrack.Simulator().step({"throttle_pedal": 0.2})
    plain = out.to_dict()
    assert type(plain) is dict and list(plain) == list(OUTPUT_NAMES)
    assert all(type(v) is float for v in plain.values())
    assert json.loads(json.dumps(plain)) == dict(out)
