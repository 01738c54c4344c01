"""Vehicle file validation (docs/reference/vehicle-data.md, docs/reference/scenarios.md#format): one error that lists
every problem, each with the
file, the key, the value and what is allowed."""

import math
import re
from pathlib import Path

import pytest

from script_helpers import load_script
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


# --- the parameter table: P and pack() come from the schema (docs/reference/vehicle-data.md#every-key) ---


def _param_tool():
    return load_script("tools/param_index.py")


def test_the_typed_index_and_the_key_table_match_the_schema():
    from singletrack import _param_index

    tool = _param_tool()
    assert tool.ENUM.read_text(encoding="utf-8") == tool.enum_module(), "run python tools/param_index.py"
    page = tool.PAGE.read_text(encoding="utf-8")
    assert tool.render(page) == page, "docs/reference/vehicle-data.md is stale: run python tools/param_index.py"
    assert [(m.name, int(m)) for m in _param_index.P] == [(m.name, int(m)) for m in P]


def test_index_runs_read_by_offset_stay_together():
    """Code reads ``P.RATIO_R + gear + 1`` and ``P.C_KAPPA_F + axle``: those runs must be contiguous."""
    assert [P.RATIO_R + g + 1 for g in range(-1, 7)] == [P.RATIO_R, P.RATIO_N] + [P[f"RATIO_{g}"] for g in range(1, 7)]
    for stem in ("C_KAPPA", "C_ALPHA", "D_LOW", "KAPPA_PEAK", "SIGMA", "J"):
        front, rear = (P[f"{stem}_F"], P[f"{stem}_R"]) if stem != "J" else (P.J_FRONT, P.J_REAR)
        assert rear == front + 1, stem
    assert list(P) == sorted(P) and P.N == len(P) - 1 and [int(m) for m in P] == list(range(len(P)))


def _toml():
    import tomllib

    return tomllib.loads(REFERENCE.read_text(encoding="utf-8"))


@pytest.mark.parametrize("variant", ["default", "thesis"])
def test_pack_against_a_hand_conversion_of_the_file(variant):
    f = _toml()
    p, tab = pack(load_vehicle(), variant)
    rpm = math.pi / 30.0  # rpm -> rad/s
    assert p[P.IDLE_SPEED] == pytest.approx(f["engine"]["idle_speed_rpm"] * rpm, rel=1e-15)
    assert p[P.MAX_SPEED] == pytest.approx(f["engine"]["max_speed_rpm"] * rpm, rel=1e-15)
    assert p[P.UP_FULL] == pytest.approx(f["automatic"]["upshift_speed_full_rpm"] * rpm, rel=1e-15)
    assert p[P.DELTA_MAX] == pytest.approx(math.radians(f["steering"]["max_road_wheel_angle_deg"]), rel=1e-15)
    assert p[P.CX] == f["aero"]["drag_coefficient"] and p[P.MASS] == f["body"]["mass_kg"]
    assert p[P.BREAKAWAY] == f["engine"]["breakaway_torque_nm"]
    assert p[P.CG_B] == pytest.approx(f["body"]["wheelbase_m"] - f["body"]["cg_to_front_axle_m"], rel=1e-15)
    assert p[P.WHEEL_INERTIA_TOTAL] == pytest.approx(4 * f["wheels"]["inertia_each_kgm2"], rel=1e-15)
    assert p[P.RATIO_R] == -f["gearbox"]["reverse_ratio"] and p[P.RATIO_N] == 0.0
    assert [p[P.RATIO_R + g + 1] for g in range(1, 7)] == f["gearbox"]["forward_ratios"]
    assert p[P.DRIVEN_REAR] == (1.0 if f["final_drive"]["driven_axle"] == "rear" else 0.0)
    assert p[P.N_FULL_LOAD] == len(f["engine"]["full_load_speed_rpm"]) and p[P.FADE_WIDTH] == pytest.approx(
        100 * rpm, rel=1e-15
    )
    speeds = f["engine"]["full_load_speed_rpm"]
    assert tab[0, : len(speeds)] == pytest.approx([s * rpm for s in speeds], rel=1e-15)
    flags = [m for m in P if m.name.startswith("F_")]
    assert all(p[m] == (1.0 if variant == "default" else 0.0) for m in flags)


def _si_scale_from_the_name(key: str) -> float:
    """The unit conversion a key's name asks for, by its suffix (independent of Key.scale)."""
    return math.pi / 30.0 if key.endswith(("_rpm", "_rpmpsqrtnm")) else math.pi / 180.0 if key.endswith("_deg") else 1.0


def test_every_packed_key_lands_in_its_entry_with_its_scale():
    """Change one key at a time: its own entry moves to value x (rpm/deg -> SI), no other packed key's does."""
    from singletrack.params import PACKED_KEYS

    packed = [P[k.packed] for k in PACKED_KEYS]
    assert len(set(packed)) == len(packed) and {k.packed for k in PACKED_KEYS} <= set(P.__members__)
    for k in PACKED_KEYS:
        # [torque_converter] keys on the car that has one (the E90 has none)
        base = load_vehicle("toyota_rav4_2017" if k.section == "torque_converter" else None)
        p0, _ = pack(base)
        old = base.values.get(k.path, k.default)
        delta = 1 if k.kind == "int" else 1e-3 * (abs(old) or 1.0)
        for new in (old + delta, old - delta):
            try:
                car = base.with_values({k.path: new})
                break
            except ParameterError:
                continue
        else:
            raise AssertionError(f"{k.path}: no valid neighbour of {old}")
        p, _ = pack(car)
        assert p[P[k.packed]] == pytest.approx(new * _si_scale_from_the_name(k.key), rel=1e-15), k.path
        others = [i for i in packed if i != P[k.packed]]
        assert (p[others] == p0[others]).all(), k.path


def test_an_absent_optional_key_packs_its_default():
    from singletrack.params import PACKED_KEYS

    optional = [k for k in PACKED_KEYS if not k.required]
    assert optional and all(k.default is not None for k in optional)
    data = _toml()
    del data["engine"]["breakaway_torque_nm"]
    from singletrack.params import vehicle_from_dict

    p, _ = pack(vehicle_from_dict(data, "no-breakaway", REFERENCE.parent))
    assert p[P.BREAKAWAY] == 0.0


def test_a_number_key_without_an_entry_is_one_the_derived_section_reads():
    """A new float key must name its entry of P; only these reach the core through DERIVED."""
    unpacked = {k.path for k in SCHEMA if k.kind == "float" and not k.packed}
    assert unpacked == {
        "gearbox.reverse_ratio",  # RATIO_R
        "gearbox.geometric_top_ratio",  # RATIO_1 ... RATIO_6
        "gearbox.geometric_step",
        "wheels.inertia_each_kgm2",  # WHEEL_INERTIA_TOTAL, J_FRONT, J_REAR
        "brakes.front_torque_max_nm",  # BRAKE_TORQUE_F (0 when absent: the coefficient rule)
        "brakes.rear_torque_max_nm",  # BRAKE_TORQUE_R
    }
    assert all(k.kind in ("float", "int") for k in SCHEMA if k.packed)
