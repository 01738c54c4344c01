"""Scenario names become file names: only a safe set is accepted, and every writer
builds its file names from checked names only (nothing lands outside --out)."""

import numpy as np
import pytest

import singletrack as st
from singletrack.cli import main
from singletrack.errors import ScenarioError
from singletrack.names import output_path
from singletrack.results import Result
from singletrack.scenario import Scenario, scenario_from_dict
from singletrack.signals import N_OUTPUTS

BAD_NAMES = [
    "../../x",
    "/tmp/abs",
    "a/b",
    "a\\b",
    ".hidden",
    "..",
    "",
    "x" * 65,
    "evil\u202etxt.csv",  # right-to-left override
    "tab\there",
    "nul\x00",
    "new\nline",
    "sp ace",
    "caf\u00e9",
    "\u2066isolate",
]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_scenario_file_names_are_restricted(name):
    with pytest.raises(ScenarioError, match=r"^<dict>: name = ") as err:
        scenario_from_dict({"name": name, "duration_s": 1.0})
    msg = str(err.value)
    assert "\n" not in msg and "\u202e" not in msg and "letters, digits" in msg


@pytest.mark.parametrize("name", ["test1", "my-run_2.v3", "A" * 64, "_x", "1"])
def test_safe_names_pass(name):
    assert scenario_from_dict({"name": name, "duration_s": 1.0}).name == name


def test_run_refuses_a_traversing_name_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "../../escaped"\nduration_s = 0.1\n', encoding="utf-8")
    out = tmp_path / "deep" / "out"
    assert main(["run", str(bad), "--out", str(out), "--quiet", "--plot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "name" in err[0]
    assert not list(tmp_path.rglob("escaped*"))


def test_writers_refuse_names_that_did_not_come_through_a_file(tmp_path):
    """A Scenario built in Python (no file check) cannot write outside the folder either."""
    sc = Scenario(name="../../../escaped", duration_s=0.01)
    res = st.simulate(sc)
    with pytest.raises(ScenarioError, match="name"):
        output_path(tmp_path, res.name, ".csv")
    from singletrack.plots import plot_result

    with pytest.raises(ScenarioError, match="name"):
        plot_result(res, tmp_path)
    assert not list(tmp_path.parent.rglob("escaped*"))


def test_output_path_stays_in_the_folder(tmp_path):
    p = output_path(tmp_path, "run.1", "_overview.png")
    assert p.parent == tmp_path and p.name == "run.1_overview.png"


def test_cockpit_and_replay_use_checked_names(tmp_path):
    from singletrack.realtime.cockpit import cockpit_to_csv
    from singletrack.realtime.replay import replay  # noqa: F401

    r = Result(np.zeros((1, N_OUTPUTS)), "../x")
    with pytest.raises(ScenarioError, match="name"):
        r.to_csv_in(tmp_path)
    with pytest.raises(ScenarioError, match="name"):
        cockpit_to_csv(Scenario(name="/abs/x", duration_s=0.01), ("127.0.0.1", 9), tmp_path)
