"""Vehicle file validation (docs/reference/vehicle-data.md, docs/reference/scenarios.md#format): one error that lists
every problem, each with the
file, the key, the value and what is allowed."""

import math
import re
from pathlib import Path

import pytest

from singletrack.errors import ParameterError
from singletrack.params import SCHEMA, P, load_vehicle, pack

REFERENCE = Path(__file__).resolve().parents[1] / "src" / "singletrack" / "data" / "vehicles" / "bmw_e90_320i.toml"


def _write(tmp_path, text, name="car.toml"):
    f = tmp_path / name
    f.write_text(text, encoding="utf-8")
    return f


def _edit(text, section, key, new_line):
    """Replace the line ``key = ...`` inside ``[section]`` by ``new_line`` (None deletes it)."""
    out, current, done = [], "", False
    for line in text.splitlines():
        m = re.match(r"\s*\[([^\]]+)\]", line)
        if m:
            current = m.group(1)
        if not done and current == section and re.match(rf"\s*{re.escape(key)}\s*=", line):
            done = True
            if new_line is not None:
                out.append(new_line)
            continue
        out.append(line)
    assert done, (section, key)
    return "\n".join(out) + "\n"


def _problems(path):
    with pytest.raises(ParameterError) as exc:
        load_vehicle(str(path))
    return exc.value.problems, str(exc.value)


def test_builtin_vehicle_loads_by_name_and_by_path():
    v = load_vehicle("bmw_e90_320i")
    assert v.get("body.mass_kg") == 1400.0
    assert load_vehicle(str(REFERENCE)).values == v.values


def test_pack_converts_to_si():
    p, _ = pack(load_vehicle())
    assert p[P.IDLE_SPEED] == pytest.approx(750.0 * math.pi / 30.0)
    assert p[P.DELTA_MAX] == pytest.approx(math.radians(33.0))
    assert p[P.CG_B] == pytest.approx(2.76 - 1.38)
    assert p[P.WHEEL_INERTIA_TOTAL] == pytest.approx(4.8)


def test_every_problem_in_one_error(tmp_path):
    text = REFERENCE.read_text()
    text = _edit(text, "body", "mass_kg", 'mass_kg = "heavy"')  # wrong type
    text = _edit(text, "environment", "road_friction", "road_friction = 7.5")  # out of range
    text = _edit(text, "body", "yaw_inertia_kgm2", None)  # missing
    text = _edit(text, "aero", "drag_coefficient", "drag_coefficient = 0.29\ndrag_coeff = 0.3")  # unknown
    f = _write(tmp_path, text)
    problems, message = _problems(f)
    assert len(problems) == 4, problems
    joined = "\n".join(problems)
    assert all(str(f) in p for p in problems)  # the file in every line
    assert "body.mass_kg" in joined and "'heavy'" in joined and "number" in joined
    assert "environment.road_friction" in joined and "7.5" in joined and "[0.05, 2]" in joined
    assert "missing" in joined and "body.yaw_inertia_kgm2" in joined
    assert "unknown" in joined and "aero.drag_coeff" in joined and "drag_coefficient" in joined
    assert message.startswith("4 problems")


def test_unknown_section(tmp_path):
    f = _write(tmp_path, REFERENCE.read_text() + "\n[suspension]\nspring_npm = 30000.0\n")
    problems, _ = _problems(f)
    assert len(problems) == 1 and "[suspension]" in problems[0] and "allowed" in problems[0]


def test_table_lengths_must_match(tmp_path):
    text = _edit(REFERENCE.read_text(), "engine", "drag_torque_nm", "drag_torque_nm = [12, 13, 17, 22, 28, 36, 45]")
    problems, _ = _problems(_write(tmp_path, text))
    assert len(problems) == 1
    assert "engine.drag_speed_rpm" in problems[0] and "8" in problems[0] and "7" in problems[0]
    assert "same length" in problems[0]


def test_rpm_tables_must_increase(tmp_path):
    text = _edit(
        REFERENCE.read_text(),
        "engine",
        "full_load_speed_rpm",
        "full_load_speed_rpm = [800, 1000, 1500, 2000, 2500, 3000, 3600, 3600, 4500, 5000, 5500, 6000, 6200, 6500]",
    )
    text = _edit(text, "engine", "drag_speed_rpm", "drag_speed_rpm = [800, 1000, 2000, 1500, 4000, 5000, 6000, 6500]")
    problems, _ = _problems(_write(tmp_path, text))
    assert len(problems) == 2
    fl = [p for p in problems if "full_load_speed_rpm" in p][0]
    dr = [p for p in problems if "drag_speed_rpm" in p][0]
    assert "increase" in fl and "3600" in fl
    assert "increase" in dr and "1500" in dr


def test_table_entry_out_of_range_and_wrong_type(tmp_path):
    text = _edit(
        REFERENCE.read_text(),
        "engine",
        "full_load_torque_nm",
        "full_load_torque_nm = [125, 140, -160, 172, 180, 188, 200, 198, 194, 188, 181, 173, 169.4, 160]",
    )
    text = _edit(text, "gearbox", "forward_ratios", 'forward_ratios = [4.35, 2.50, "x", 1.23, 1.00, 0.85]')
    problems, _ = _problems(_write(tmp_path, text))
    joined = "\n".join(problems)
    assert "engine.full_load_torque_nm[2] = -160" in joined
    assert "gearbox.forward_ratios[2] = 'x'" in joined


def test_bool_is_not_a_number_and_choices_are_listed(tmp_path):
    text = _edit(REFERENCE.read_text(), "body", "cg_height_m", "cg_height_m = true")
    text = _edit(text, "final_drive", "driven_axle", 'driven_axle = "all"')
    problems, _ = _problems(_write(tmp_path, text))
    joined = "\n".join(problems)
    assert "body.cg_height_m = True" in joined
    assert "final_drive.driven_axle = 'all'" in joined and "rear" in joined and "front" in joined


@pytest.mark.parametrize(
    "key",
    [
        "aero.drag_coefficient",
        "aero.lift_coefficient",
        "aero.pitch_moment_coefficient",
        "rolling_resistance.f0",
        "rolling_resistance.k_s2pm2",
    ],
)
def test_coefficients_may_be_zero(key):
    # docs/reference/scenarios.md#format: ranges admit the values tests need
    v = load_vehicle().with_values({key: 0.0})
    assert v.get(key) == 0.0


def test_lift_may_be_negative():
    assert load_vehicle().with_values({"aero.lift_coefficient": -0.3}).get("aero.lift_coefficient") == -0.3


def test_with_values_revalidates():
    with pytest.raises(ParameterError) as exc:
        load_vehicle().with_values({"body.mass_kg": -5.0, "environment.road_friction": float("nan")})
    joined = "\n".join(exc.value.problems)
    assert len(exc.value.problems) == 2 and "body.mass_kg = -5.0" in joined and "road_friction" in joined
    with pytest.raises(ParameterError, match="unknown key"):
        load_vehicle().with_values({"body.weight_kg": 1.0})


def test_not_toml_names_the_file_and_line(tmp_path):
    f = _write(tmp_path, REFERENCE.read_text() + "\nthis is = = not toml\n")
    problems, _ = _problems(f)
    assert str(f) in problems[0] and "line" in problems[0]


def test_missing_file_and_unknown_name():
    with pytest.raises(ParameterError, match="bmw_e90_320i"):
        load_vehicle("no_such_car")


def test_geometric_method_needs_its_keys(tmp_path):
    text = _edit(REFERENCE.read_text(), "gearbox", "ratio_method", 'ratio_method = "geometric"')
    text = _edit(text, "gearbox", "geometric_step", None)
    problems, _ = _problems(_write(tmp_path, text))
    assert len(problems) == 1 and "gearbox.geometric_step" in problems[0]


def test_cg_must_lie_between_the_axles(tmp_path):
    text = _edit(REFERENCE.read_text(), "body", "cg_to_front_axle_m", "cg_to_front_axle_m = 3.0")
    problems, _ = _problems(_write(tmp_path, text))
    assert "body.cg_to_front_axle_m = 3.0" in problems[0] and "wheelbase" in problems[0]


def test_every_schema_key_has_a_range_or_choices():
    for k in SCHEMA:
        if k.kind in ("float", "list"):
            assert k.lo is not None and k.hi is not None and k.lo <= k.hi, k.path
