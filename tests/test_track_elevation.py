"""Issue #22 item 2: road heights from the track file.

A track may give a road height per centre-line point (``elevation_m``); the drive sets the
model's four road-height inputs from it under each tyre, so the body pitches and rolls and the
grade pulls the car. Checked against hand values: the tyre heights on a synthetic ramp
(rise over run), the model's pitch and roll against atan(grade), its a_x against
g sin(theta) (scaled by the wheels' apparent mass, m / (m + 4 J / r^2)), the example crest of
the handling circuit against its raised cosine, and one pass through a real web process.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drive_helpers import open_stream
from realtime_helpers import server_thread, wait_until
from singletrack.drive.app import Drive, DriveConfig, TrackKeeper, axle_distances
from singletrack.params import load_vehicle
from singletrack.signals import N_INPUTS, N_OUTPUTS, U, Y
from singletrack.simulation import Simulator
from singletrack.tracks import MAX_GRADE, TrackError, load_track, track_from_dict

G = 9.80665
VEHICLE = load_vehicle(None)
A, B = axle_distances(VEHICLE)
L = A + B
HALF_TRACKS = (0.5 * float(VEHICLE.get("body.track_front_m")), 0.5 * float(VEHICLE.get("body.track_rear_m")))
#: The handling circuit's crest (scripts/make_tracks.py): its back straight runs north along
#: x = 173.433 m from y = 90 m; the crest rises from y = 115 m to 4 m at y = 215 m and falls by 315 m.
CREST_X_M = 173.433
CREST_Y0_M, CREST_LENGTH_M, CREST_HEIGHT_M = 115.0, 200.0, 4.0


def ramp(grade, **extra):
    """An open straight along +x from x = -50 to 450 m whose road height is grade * x."""
    d = {
        "schema_version": 1,
        "name": "ramp",
        "width_m": 8.0,
        "centre_line_m": [[-50.0, 0.0], [450.0, 0.0]],
        "elevation_m": [-50.0 * grade, 450.0 * grade],
        "start": {"x_m": 0.0, "y_m": 0.0, "heading_deg": 0.0},
    }
    d.update(extra)
    return track_from_dict(d, "ramp.toml")


def keeper(track):
    return TrackKeeper(track, A, B, half_tracks_m=HALF_TRACKS)


def run(track, seconds, **initial):
    """The model with the track's road heights under its tyres as the drive sets them; coasting
    in neutral (no pedal). The output rows, one per step."""
    k = keeper(track)
    sim = Simulator(initial=initial)
    u = np.zeros(N_INPUTS)
    u[U.CONTACT_KEY] = 1.0
    y = np.zeros(N_OUTPUTS)
    sim.outputs_array(u, y)
    rows = []
    for _ in range(int(round(seconds / sim.dt))):
        k.update(y)
        u[U.Z_FR], u[U.Z_FL], u[U.Z_RR], u[U.Z_RL] = k.heights_m
        sim.step_array(u, y)
        rows.append(y.copy())
    return np.array(rows)


# ---------------------------------------------------------------------------- the track file


def test_the_handling_circuit_has_its_crest_and_other_tracks_are_flat():
    t = load_track("handling_circuit")
    z = t.elevation_m
    assert z is not None and len(z) == len(t.x_m)
    assert z.max() == pytest.approx(CREST_HEIGHT_M, abs=1e-3) and z.min() == 0.0
    hill = z > 0
    assert np.all(np.abs(t.x_m[hill] - CREST_X_M) < 1e-6)  # on the straight
    assert CREST_Y0_M < t.y_m[hill].min() and t.y_m[hill].max() < CREST_Y0_M + CREST_LENGTH_M
    for y, want in ((CREST_Y0_M + 50.0, 2.0), (CREST_Y0_M + 100.0, 4.0), (CREST_Y0_M + 150.0, 2.0), (50.0, 0.0)):
        assert t.elevation_at(CREST_X_M, y) == pytest.approx(want, abs=0.01)
    d = t.to_dict()
    assert d["elevation_m"] == pytest.approx(z.tolist())
    assert len(d["elevation_m"]) == len(d["centre_line_m"])  # what view3d.js takes
    for name in ("skidpad", "iso3888_lane_change"):
        flat = load_track(name)
        assert flat.elevation_m is None and flat.to_dict()["elevation_m"] is None
        assert flat.elevation_at(0.0, 0.0) == 0.0


def test_heights_are_linear_along_the_line_and_level_across_it(tmp_path):
    path = tmp_path / "hill.toml"
    path.write_text(
        'schema_version = 1\nname = "hill"\nclosed = true\nwidth_m = 6.0\n'
        "centre_line_m = [[0, 0], [20, 0], [20, 20], [0, 20]]\nelevation_m = [0.0, 2.0, 2.0, 1.0]\n"
    )
    t = load_track(path)
    assert t.elevation_at(5.0, 0.0) == pytest.approx(0.5)  # a quarter of the way up 2 m
    assert t.elevation_at(5.0, 2.5) == pytest.approx(0.5)  # beside the centre line: its height
    assert t.elevation_at(20.0, 10.0) == pytest.approx(2.0)
    assert t.elevation_at(10.0, 20.0) == pytest.approx(1.5)
    assert t.elevation_at(0.0, 5.0) == pytest.approx(0.25)  # the closing segment, 1 m back to 0


GOOD = {"schema_version": 1, "name": "t", "width_m": 5.0, "centre_line_m": [[0, 0], [10, 0], [20, 0]]}


@pytest.mark.parametrize(
    "change, words",
    [
        ({"elevation_m": [0.0, 1.0]}, ["elevation_m has 2 values", "3 heights"]),
        ({"elevation_m": 3.0}, ["elevation_m has 3.0", "one per centre_line_m point"]),
        ({"elevation_m": [0.0, True, 0.0]}, ["elevation_m[1] = True", "finite number"]),
        ({"elevation_m": [0.0, float("nan"), 0.0]}, ["elevation_m[1] = nan"]),
        ({"elevation_m": [0.0, 0.0, 2e4]}, ["elevation_m[2] = 20000", "±10000 m"]),
        ({"elevation_m": [0.0, 3.5, 3.5]}, ["elevation_m[0] = 0 to elevation_m[1] = 3.5", "35.0 % grade", "30 %"]),
        (
            {"closed": True, "centre_line_m": [[0, 0], [10, 0], [10, 10], [0, 1]], "elevation_m": [0, 0, 0, 0.5]},
            ["elevation_m[3] = 0.5 to elevation_m[0] = 0 m over 1 m", "50.0 % grade"],  # the closing segment
        ),
    ],
)
def test_bad_elevations_get_one_line_naming_key_and_value(change, words):
    with pytest.raises(TrackError) as e:
        track_from_dict({**GOOD, **change}, "t.toml")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("t.toml: ")
    for w in words:
        assert w in msg


def test_the_steepest_allowed_grade_loads():
    t = track_from_dict({**GOOD, "elevation_m": [0.0, 10.0 * MAX_GRADE, 0.0]}, "t.toml")
    assert t.elevation_at(15.0, 0.0) == pytest.approx(5.0 * MAX_GRADE)


# ---------------------------------------------------------------------------- the road inputs


def test_tyre_heights_on_a_ramp_are_rise_over_run():
    grade = 0.05
    track = ramp(grade)
    car = keeper(track).car
    zfr, zfl, zrr, zrl = track.tyre_heights(car, 50.0, 0.0, 0.0)  # heading up the ramp
    assert (zfr, zfl) == pytest.approx((grade * (50.0 + A),) * 2)
    assert (zrr, zrl) == pytest.approx((grade * (50.0 - B),) * 2)
    zfr, zfl, zrr, zrl = track.tyre_heights(car, 50.0, 0.0, math.pi / 2)  # across it, heading +y: left is -x
    assert zfr - zfl == pytest.approx(grade * 2 * HALF_TRACKS[0])
    assert zrr - zrl == pytest.approx(grade * 2 * HALF_TRACKS[1])
    assert track.start_tyre_heights(car) == pytest.approx((grade * A, grade * A, -grade * B, -grade * B))
    assert keeper(track).heights_m == pytest.approx((grade * A, grade * A, -grade * B, -grade * B))
    assert load_track("skidpad").tyre_heights(car, 0.0, 0.0, 0.0) == (0.0, 0.0, 0.0, 0.0)


def test_the_body_pitches_up_the_ramp_and_rolls_across_it():
    grade = 0.05
    theta_deg = math.degrees(math.atan(grade))
    up = run(ramp(grade), 0.2, vx_mps=5.0)
    # ISO: nose down +, so uphill is nose up (-); the CoG rides on the road
    assert up[-1, Y.PITCH_DEG] == pytest.approx(-theta_deg, rel=1e-9)
    assert up[-1, Y.ROLL_DEG] == pytest.approx(0.0, abs=1e-12)
    assert up[-1, Y.Z_M] == pytest.approx(grade * up[-1, Y.X_M], abs=grade * 5.0 * 0.011)  # heights every 10 ms
    across = run(ramp(grade), 0.05, x_m=50.0, heading_deg=90.0)
    # the left side (-x) is the low one: right side down is +, so the roll is -theta
    assert across[-1, Y.ROLL_DEG] == pytest.approx(-theta_deg, rel=1e-9)
    assert across[-1, Y.PITCH_DEG] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("grade", [0.1, -0.1])
def test_the_grade_pulls_the_car_by_g_sin_theta(grade):
    window = (0.05, 0.3)  # s: both cars still near 10 m/s, so drag and rolling resistance match
    flat = run(ramp(0.0), window[1], vx_mps=10.0)
    hill = run(ramp(grade), window[1], vx_mps=10.0)
    sel = flat[:, Y.TIME_S] >= window[0]
    extra_ax = float(np.mean(hill[sel, Y.AX_MPS2] - flat[sel, Y.AX_MPS2]))
    m = float(VEHICLE.get("body.mass_kg"))
    j, r = float(VEHICLE.get("wheels.inertia_each_kgm2")), float(VEHICLE.get("wheels.dynamic_radius_m"))
    want = -G * math.sin(math.atan(grade)) * m / (m + 4.0 * j / r**2)  # in neutral the wheels spin with the car
    assert extra_ax == pytest.approx(want, rel=0.01)


def test_the_example_crest_pitches_the_body_by_its_steepest_grade():
    """Coasting north over the handling circuit's crest from 20 m/s: the pitch reaches
    -atan(pi h / L) (nose up) on the way up, a quarter of the crest in, and +atan(pi h / L) a
    quarter from its end; the CoG rises to the crest's height; the road is level across."""
    rows = run(load_track("handling_circuit"), 10.5, x_m=CREST_X_M, y_m=100.0, heading_deg=90.0, vx_mps=20.0)
    steepest_deg = math.degrees(math.atan(math.pi * CREST_HEIGHT_M / CREST_LENGTH_M))  # 3.6 deg
    pitch = rows[:, Y.PITCH_DEG]
    i_up, i_down = int(np.argmin(pitch)), int(np.argmax(pitch))
    assert pitch[i_up] == pytest.approx(-steepest_deg, rel=0.02)
    assert pitch[i_down] == pytest.approx(steepest_deg, rel=0.02)
    assert rows[i_up, Y.Y_M] == pytest.approx(CREST_Y0_M + 0.25 * CREST_LENGTH_M, abs=4.0)  # within a 4 m chord
    assert rows[i_down, Y.Y_M] == pytest.approx(CREST_Y0_M + 0.75 * CREST_LENGTH_M, abs=4.0)
    assert rows[:, Y.Z_M].max() == pytest.approx(CREST_HEIGHT_M, abs=0.02)
    assert np.max(np.abs(rows[:, Y.ROLL_DEG])) < 1e-9
    assert rows[-1, Y.Y_M] > CREST_Y0_M + CREST_LENGTH_M - 30.0  # it went over


# ---------------------------------------------------------------------------- the web process


def test_the_drive_sends_the_road_heights_and_the_page_gets_them(tmp_path):
    """Driving up a 5 % ramp through a web process and an internal-clock server: the inputs
    forwarded carry the tyres' heights (front minus rear = grade * wheelbase, whatever the lag),
    the car pitches nose up by atan(grade), and the page's track has the heights."""
    grade = 0.05
    track = tmp_path / "ramp.toml"
    track.write_text(
        'schema_version = 1\nname = "ramp"\nwidth_m = 8.0\ncentre_line_m = [[-50.0, 0.0], [450.0, 0.0]]\n'
        f"elevation_m = [{-50.0 * grade}, {450.0 * grade}]\n[start]\nx_m = 0.0\ny_m = 0.0\nheading_deg = 0.0\n"
    )
    with server_thread(clock="internal") as srv:
        d = Drive(DriveConfig(port=0, track=str(track), server=srv.address, device_file=str(tmp_path / "dev.json")))
        d.start()
        try:
            s = d.session
            sock, f, hello = open_stream(d, "tab-1")
            try:
                assert hello["owner"] is True
                cfg = _config(d)
                assert cfg["track"]["elevation_m"] == pytest.approx([-50.0 * grade, 450.0 * grade])
                seq = 0

                def up():
                    nonlocal seq
                    seq += 1
                    s.controls("tab-1", {"tab": "tab-1", "seq": seq, "keys": ["ArrowUp"], "active": True})
                    return s.frame is not None and float(s.frame[Y.X_M]) > 5.0

                wait_until(up, 30.0, "the car 5 m up the ramp")
                msg = s.frame_message()
            finally:
                f.close()
                sock.close()
        finally:
            d.close()
    u, y = msg["u"], msg["y"]
    assert u[U.Z_FR] == pytest.approx(u[U.Z_FL]) and u[U.Z_RR] == pytest.approx(u[U.Z_RL])
    assert u[U.Z_FR] - u[U.Z_RR] == pytest.approx(grade * L, rel=1e-9)
    assert u[U.Z_FR] == pytest.approx(grade * (y[Y.X_M] + A), abs=0.5 * grade)  # under the car, give or take the lag
    assert y[Y.PITCH_DEG] == pytest.approx(-math.degrees(math.atan(grade)), rel=1e-6)


def _config(drive):
    import http.client

    host, port = drive.http.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=10)
    conn.request("GET", "/api/config", headers={"X-Singletrack-Token": drive.token})
    data = conn.getresponse().read()
    conn.close()
    return json.loads(data)
