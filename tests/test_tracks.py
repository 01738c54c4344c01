"""Track files: geometry against analytic values, and one-line errors for bad files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from singletrack.tracks import Footprint, TrackError, builtin_track_names, load_track, nearest_segment, track_from_dict
from singletrack.validation.dlc import DoubleLaneChange


def test_builtin_tracks_present():
    assert set(builtin_track_names()) >= {"handling_circuit", "skidpad", "iso3888_lane_change"}


def test_skidpad_is_a_40m_circle():
    t = load_track("skidpad")
    n = len(t.x_m)
    # an inscribed polygon whose points are written to 1 mm
    assert t.length_m == pytest.approx(n * 2 * 40.0 * math.sin(math.pi / n), rel=1e-5)
    assert np.allclose(t.curvature_1pm, 1 / 40.0, rtol=5e-3)
    assert t.curvature_at(37.0) == pytest.approx(1 / 40.0, rel=5e-3)


def test_circuit_closes_with_one_full_turn_and_length_in_range():
    t = load_track("handling_circuit")
    assert t.closed
    assert 1000.0 <= t.length_m <= 3000.0
    total_turn = float(np.sum(t.curvature_1pm * 0.5 * (t.seg_len_m + np.roll(t.seg_len_m, 1))))
    assert total_turn == pytest.approx(2 * math.pi, abs=1e-9)


@pytest.mark.parametrize("name", ["handling_circuit", "skidpad", "iso3888_lane_change"])
def test_projection_of_offset_points(name):
    t = load_track(name)
    for s in np.linspace(5.0, t.length_m - 5.0, 13):
        x, y, h = t.point_at(s)
        for d in (-1.5, 0.0, 2.0):
            proj = t.project(x - d * math.sin(h), y + d * math.cos(h))
            assert proj.lateral_m == pytest.approx(d, abs=1e-6 + 0.05 * abs(d))
            assert t.wrap(proj.s_m - s + 1.0) == pytest.approx(1.0, abs=0.2)


def test_closed_track_wraps_arc_length():
    t = load_track("skidpad")
    assert t.point_at(t.length_m + 3.0) == pytest.approx(t.point_at(3.0))
    assert t.wrap(-1.0) == pytest.approx(t.length_m - 1.0)


def test_lane_change_cones_are_the_iso_layout():
    t = load_track("iso3888_lane_change")
    cx, cy = DoubleLaneChange(1.817).cones()
    assert np.allclose(t.cones_m, np.column_stack([cx, cy]), atol=1e-3)


GOOD = {"schema_version": 1, "name": "t", "width_m": 5.0, "centre_line_m": [[0, 0], [10, 0]]}


def test_cones_inside_outline():
    t = track_from_dict({**GOOD, "cones_m": [[5, 0], [5, 3]]})
    assert t.cones_inside(5.0, 0.0, 0.0, 2.0, 2.0, 0.9).tolist() == [0]
    assert t.cones_inside(5.0, 3.0, math.pi / 2, 2.0, 2.0, 0.9).tolist() == [1]


@pytest.mark.parametrize(
    "change, words",
    [
        ({"widht_m": 5}, "unknown key 'widht_m'"),
        ({"width_m": 0.1}, "width_m = 0.1"),
        ({"width_m": float("nan")}, "width_m = nan"),
        ({"centre_line_m": [[0, 0], [0, 0]]}, "coincide"),
        ({"centre_line_m": [[0, 0], [1, "a"]]}, "centre_line_m[1]"),
        ({"centre_line_m": [[0, 0]]}, "needs at least 2"),
        ({"name": "../../x"}, "name = '../../x'"),
        ({"schema_version": 7}, "schema_version = 7"),
        ({"start": {"heading": 3}}, "start.heading"),
        ({"closed": "yes"}, "closed = 'yes'"),
    ],
)
def test_bad_tracks_named(change, words):
    with pytest.raises(TrackError) as info:
        track_from_dict({**GOOD, **change}, "f.toml")
    assert words in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_files_named(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("name = [", encoding="utf-8")
    with pytest.raises(TrackError, match="bad.toml: not valid TOML"):
        load_track(p)
    p.write_bytes(b"name = '\xff'")
    with pytest.raises(TrackError, match="bad.toml: not UTF-8"):
        load_track(p)
    with pytest.raises(TrackError, match="not a built-in track"):
        load_track(tmp_path / "none.toml")


# ---- the one polyline search and the car's footprint ---------------------------------------------


def segment_distances(xs, ys, px, py):
    """Distance of (px, py) to each segment, by numpy (an independent reference)."""
    ax, ay, bx, by = xs[:-1], ys[:-1], xs[1:], ys[1:]
    dx, dy = bx - ax, by - ay
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(ax + t * dx - px, ay + t * dy - py)


def test_nearest_segment_on_points_and_on_rows_agree_with_a_brute_force_search():
    track = load_track("handling_circuit")
    xs = np.append(track.x_m, track.x_m[0])  # the closed line as points, the closing one included
    ys = np.append(track.y_m, track.y_m[0])
    rng = np.random.default_rng(3)
    lo, hi = [min(xs) - 20.0, min(ys) - 20.0], [max(xs) + 20.0, max(ys) + 20.0]
    for px, py in rng.uniform(lo, hi, (200, 2)):
        d = segment_distances(xs, ys, px, py)
        on_points, t = nearest_segment((xs, ys), False, 0, px, py, 0.0, math.inf, True)
        on_rows, _ = nearest_segment(track.rows, True, 0, px, py, 0.0, math.inf, False)
        for found in (on_points, on_rows, track.project(px, py).segment):  # a tie at a shared point may go either way
            assert d[found] == pytest.approx(d.min(), abs=1e-9)
        assert 0.0 <= t <= 1.0


def test_nearest_segment_never_goes_back_and_looks_ahead_from_the_end_of_its_segment():
    xs = np.arange(0.0, 101.0, 10.0)  # a straight line of ten 10 m segments along x
    ys = np.zeros_like(xs)
    # the point is over segment 2, the search starts at segment 5: without a window back it stays there
    assert nearest_segment((xs, ys), False, 5, 25.0, 1.0, 0.0, 30.0, True)[0] == 5
    assert nearest_segment((xs, ys), False, 5, 25.0, 1.0, 30.0, 30.0, True)[0] == 2
    # a point over segment 9 from segment 5: 30 m beyond the end of segment 5 reaches segments 6..9
    assert nearest_segment((xs, ys), False, 5, 95.0, 1.0, 0.0, 30.0, True)[0] == 9
    # counted from the start of segment 5 the same 30 m reach segment 8 only
    assert nearest_segment((xs, ys), False, 5, 95.0, 1.0, 0.0, 30.0, False)[0] == 8


def test_the_footprint_puts_axles_and_tyres_about_the_cog():
    car = Footprint(1.2, 1.5, (0.8, 0.7))
    # heading +y (90 deg): ahead is +y, the car's left is -x
    (fx, fy), (rx, ry) = car.axles(10.0, 20.0, math.pi / 2)
    assert (fx, fy) == pytest.approx((10.0, 21.2)) and (rx, ry) == pytest.approx((10.0, 18.5))
    fr, fl, rr, rl = car.tyres(10.0, 20.0, math.pi / 2)
    assert fr == pytest.approx((10.8, 21.2)) and fl == pytest.approx((9.2, 21.2))
    assert rr == pytest.approx((10.7, 18.5)) and rl == pytest.approx((9.3, 18.5))
    skidpad = load_track("skidpad")
    front, rear = skidpad.axle_ground(car, skidpad.start_x_m, skidpad.start_y_m, skidpad.start_heading_rad)
    assert front[2] and rear[2]  # both axles on the road at the start pose
    assert skidpad.start_tyre_heights(car) == (0.0, 0.0, 0.0, 0.0)  # a flat track
