"""Tyre data: .tir files, the vehicle file's [tyre_model] tables, schema versions."""

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from singletrack import tyre_data as td
from singletrack.errors import ParameterError
from singletrack.params import load_vehicle, vehicle_from_dict
from singletrack.physics.pac2002 import NAMES, TC

E90 = resources.files("singletrack") / "data" / "vehicles" / "bmw_e90_320i.toml"
REFERENCE_TIR = resources.files("singletrack") / "data" / "tyres" / "sedan_pac02.tir"
COMBINED = {k.lower(): v for k, v in td.REFERENCE_COMBINED.items()}


def _e90() -> dict:
    return tomllib.loads(E90.read_text(encoding="utf-8"))


def _write(tmp_path: Path, data: dict, name="car.toml") -> Path:
    lines = []

    def emit(prefix, table):
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        if prefix:
            lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml(v)}")
        for k, v in table.items():
            if isinstance(v, dict):
                emit(f"{prefix}.{k}" if prefix else k, v)

    emit("", data)
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _toml(v):
    if isinstance(v, str):
        return '"' + v + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v)


def test_reference_file_is_read_with_its_numbers():
    entries = td.parse_tir(REFERENCE_TIR.read_text(encoding="utf-8"))
    assert entries["PKY1"] == -21.92 and entries["FNOMIN"] == 4850.0 and entries["UNLOADED_RADIUS"] == 0.344
    assert entries["PROPERTY_FILE_FORMAT"] == "PAC2002" and entries["TYRESIDE"] == "LEFT"
    assert entries["PEX4"] == -3.7604e-05 and entries["QEZ3"] == 0.0
    assert "BREFF" in entries  # [VERTICAL] is read, [SHAPE]'s table rows are not entries


def test_parser_comments_quotes_and_unknown_sections():
    text = """$ comment
[MODEL]
PROPERTY_FILE_FORMAT = "PAC2002"   $ double quotes
[MYSTERY_SECTION]
PCX1 = 99                $ ignored: unknown section
[LONGITUDINAL_COEFFICIENTS]
pcx1 = 1.5 $ lower case name
PDX1=1.2
[SHAPE]
{radial width}
 1.0 0.0
"""
    e = td.parse_tir(text)
    assert e == {"PROPERTY_FILE_FORMAT": "PAC2002", "PCX1": 1.5, "PDX1": 1.2}


def test_e90_tyres_come_from_the_reference_file_and_its_combined_coefficients():
    v = load_vehicle()
    tm = v.tyre_model
    assert "sedan_pac02" in tm.source
    assert tm.front["PKY1"] == -21.92 and tm.rear["PDX1"] == 1.1739
    for k, x in td.REFERENCE_COMBINED.items():
        assert tm.front[k] == x and tm.rear[k] == x
    assert (tm.front["LKY"], tm.rear["LKY"]) == (0.7925, 1.034)
    assert tm.front["QBZ10"] == 0.0 and tm.front["LMUY"] == 1.0 and tm.front["FZMAX"] == 10125.0
    front, rear = td.tyre_arrays(v)
    assert front.dtype == np.float64 and front.shape == (TC.N,)
    assert front[TC.LKY] == 0.7925 and rear[TC.LKY] == 1.034 and front[TC.PCY1] == 1.3507


def test_missing_coefficient_is_named_with_the_file(tmp_path):
    text = REFERENCE_TIR.read_text(encoding="utf-8").replace("PDY2 ", "XDY2 ")
    (tmp_path / "t.tir").write_text(text, encoding="utf-8")
    data = _e90()
    data["tyre_model"]["tyre_file"] = "t.tir"
    with pytest.raises(ParameterError) as e:
        load_vehicle(_write(tmp_path, data))
    msg = str(e.value)
    assert "missing PAC2002 coefficient PDY2" in msg and "t.tir" in msg and "\n" not in msg


def test_without_combined_coefficients_they_are_named():
    with pytest.raises(ParameterError, match=r"missing PAC2002 coefficients RBX1, RBX2.*RVY6"):
        td.tyre_model_from_table({"tyre_file": "sedan_pac02.tir"}, "car.toml")


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("rbx1", "13", r"RBX1 = '13': must be a finite number"),
        ("rbx1", math.nan, r"RBX1 = nan: must be a finite number"),
        ("rbx1", math.inf, r"RBX1 = inf"),
        ("rbx1", True, r"RBX1 = True"),
        ("fnomin", -1.0, r"FNOMIN = -1.0: must be positive"),
        ("pky1", 21.92, r"PKY1 = 21.92: must be negative"),
        ("zzz9", 1.0, r"unknown key tyre_model.zzz9"),
    ],
)
def test_bad_values_are_named(key, value, match):
    table = {"tyre_file": "sedan_pac02", **COMBINED, key: value}
    with pytest.raises(ParameterError, match=match):
        td.tyre_model_from_table(table, "car.toml")


def test_bad_number_in_the_tir_file_is_named(tmp_path):
    text = REFERENCE_TIR.read_text(encoding="utf-8").replace("= 1.3507", "= 1.35x07")
    (tmp_path / "bad.tir").write_text(text, encoding="utf-8")
    with pytest.raises(ParameterError, match=r"bad.tir: PCY1 = '1.35x07': must be a finite number"):
        td.tyre_model_from_table({"tyre_file": "bad.tir", **COMBINED}, "car.toml", tmp_path)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("='PAC2002'", "='MF_61'", r"PROPERTY_FILE_FORMAT = 'MF_61'"),
        ("LENGTH                   ='meter'", "LENGTH = 'mm'", r"LENGTH = 'mm': only SI"),
    ],
)
def test_other_formats_and_units_are_refused(tmp_path, old, new, match):
    text = REFERENCE_TIR.read_text(encoding="utf-8")
    assert old in text
    (tmp_path / "x.tir").write_text(text.replace(old, new), encoding="utf-8")
    with pytest.raises(ParameterError, match=match):
        td.tyre_model_from_table({"tyre_file": "x.tir", **COMBINED}, "car.toml", tmp_path)


def test_tyre_file_not_found_names_both_places(tmp_path):
    data = _e90()
    data["tyre_model"]["tyre_file"] = "nowhere.tir"
    with pytest.raises(
        ParameterError, match=r"car.toml: tyre_model.tyre_file = 'nowhere.tir': no such file.*sedan_pac02"
    ):
        load_vehicle(_write(tmp_path, data))


def test_tyre_file_relative_to_the_vehicle_file_and_overrides(tmp_path):
    sub = tmp_path / "tyres"
    sub.mkdir()
    (sub / "mine.tir").write_text(
        REFERENCE_TIR.read_text(encoding="utf-8").replace("= 1.0489 ", "= 0.95 "), encoding="utf-8"
    )
    data = _e90()
    data["tyre_model"]["tyre_file"] = "tyres/mine.tir"
    data["tyre_model"]["lmux"] = 0.9  # both axles
    data["tyre_model"]["rear"]["lmux"] = 0.8  # the rear wins
    v = load_vehicle(_write(tmp_path, data))
    tm = v.tyre_model
    assert tm.front["PDY1"] == 0.95 and tm.source.endswith("mine.tir")
    assert tm.front["LMUX"] == 0.9 and tm.rear["LMUX"] == 0.8
    assert v.with_values({"body.mass_kg": 1500.0}).tyre_model.rear["LMUX"] == 0.8


def test_complete_tables_need_no_file():
    table = td.tyre_model_toml(load_vehicle().tyre_model)
    tm = td.tyre_model_from_table(table, "inline")
    assert tm.front == load_vehicle().tyre_model.front and tm.rear == load_vehicle().tyre_model.rear


def test_aligning_coefficients_are_all_or_none():
    base = {k: v for k, v in td.parse_tir(REFERENCE_TIR.read_text(encoding="utf-8")).items() if k in NAMES}
    no_q = {k.lower(): v for k, v in base.items() if not k.startswith("Q")}
    tm = td.tyre_model_from_table({**no_q, **COMBINED}, "inline")
    assert tm.front["QDZ1"] == 0.0 and tm.front["QBZ1"] == 0.0
    from singletrack.physics.pac2002 import axle_forces

    assert axle_forces(0.0, 0.05, 6867.0, 1.0, tm.arrays()[0], 0)[2] == 0.0
    with pytest.raises(ParameterError, match=r"missing PAC2002 coefficients QBZ2"):
        td.tyre_model_from_table({**no_q, **COMBINED, "qbz1": 10.0}, "inline")


def test_schema_1_file_without_tyre_model_still_loads():
    """Rule: the reference tyre with LKY matched to [tyre_front]/[tyre_rear] B C F_z. On the
    E90 it gives back the LKY chosen by hand for its [tyre_model] (to the 4 digits kept)."""
    data = _e90()
    del data["tyre_model"]
    data["schema_version"] = 1
    v = vehicle_from_dict(data, "old.toml")
    assert "no [tyre_model]" in v.tyre_model.source
    assert v.tyre_model.front["LKY"] == pytest.approx(0.7925, abs=1e-4)
    assert v.tyre_model.rear["LKY"] == pytest.approx(1.034, abs=1e-3)


def test_schema_versions():
    data = _e90()
    data["schema_version"] = 3
    with pytest.raises(ParameterError, match=r"schema_version = 3: must be an integer in \[1, 2\]"):
        vehicle_from_dict(data, "x.toml")
    data["schema_version"] = 1
    with pytest.raises(ParameterError, match=r"\[tyre_model\] needs schema_version = 2"):
        vehicle_from_dict(data, "x.toml")


def test_shipped_tyre_says_where_it_comes_from():
    text = REFERENCE_TIR.read_text(encoding="utf-8")
    assert "Project Chrono" in text and "BSD-3-Clause" in text and "CommonRoad" in text
    assert "sedan_pac02" in td.builtin_tyre_names()


def test_fmu_embeds_the_tyres_of_a_vehicle_object(tmp_path):
    """A Vehicle object (or a file whose .tir would not travel) is embedded with its tyres
    written out in full, so the FMU's copy reads back the same coefficients."""
    from singletrack.fmu.build import _vehicle_text

    sub = tmp_path / "t"
    sub.mkdir()
    (sub / "own.tir").write_text(
        REFERENCE_TIR.read_text(encoding="utf-8").replace("= 1.3507", "= 1.4"), encoding="utf-8"
    )
    data = _e90()
    data["tyre_model"]["tyre_file"] = "t/own.tir"
    own = _write(tmp_path, data)
    for vehicle in (load_vehicle().with_values({"body.mass_kg": 1500.0}), str(own)):
        veh, text = _vehicle_text(vehicle)
        back = vehicle_from_dict(tomllib.loads(text), "embedded")
        assert back.values == veh.values
        assert back.tyre_model.front == veh.tyre_model.front and back.tyre_model.rear == veh.tyre_model.rear
    assert load_vehicle(str(own)).tyre_model.front["PCY1"] == 1.4
