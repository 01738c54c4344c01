"""Issue #22 items 3-5 on the server side: friction zones on tracks, off-track and lap validity,
the best lap, the delta and the ghost, pause, and ``drive --ghost LOG``.

Track geometry and lap bookkeeping are checked on synthetic poses against hand values (a car
on an exact circle at a known angular speed); the friction against the model's own physics
(the steady lateral acceleration on a circle, bounded by mu g on a wet ring); pause and the
forwarded frictions through a real web process and an internal-clock server on 127.0.0.1.
"""

from __future__ import annotations

import http.client
import json
import math
import time

import numpy as np
import pytest

from drive_helpers import open_stream
from realtime_helpers import server_thread, wait_until
from singletrack.cli import main
from singletrack.drive.app import Drive, DriveConfig, DriveError, TrackKeeper, axle_distances, load_ghost
from singletrack.params import load_vehicle
from singletrack.realtime import protocol as pr
from singletrack.realtime.log import IN0, OUT0, open_log, read_log
from singletrack.realtime.replay import replay
from singletrack.signals import N_INPUTS, N_OUTPUTS, N_STATE, U, Y
from singletrack.simulation import Simulator
from singletrack.tracks import MU_RANGE, SURFACE_KINDS, TrackError, load_track, track_from_dict

G = 9.80665
R = 40.0  # the skidpad's radius; its centre is (0, 40) and the car starts at (0, 0) heading east


def circle_track(**extra):
    phi = np.linspace(-math.pi / 2, 1.5 * math.pi, 64, endpoint=False)
    d = {
        "schema_version": 1,
        "name": "circle",
        "closed": True,
        "width_m": 6.0,
        "centre_line_m": np.column_stack([R * np.cos(phi), R + R * np.sin(phi)]).tolist(),
    }
    d.update(extra)
    return track_from_dict(d, "circle.toml")


# ---------------------------------------------------------------------------- the track file


def test_the_skidpad_has_a_wet_half_and_grass_beside_the_road():
    t = load_track("skidpad")
    assert [(z.name, z.kind, z.mu) for z in t.surfaces] == [("wet_half", "wet", 0.5)]
    assert (t.off_road.kind, t.off_road.mu) == ("grass", 0.4)
    # the far half (north of the centre, y > 40) is wet; the start (south) is dry road
    assert t.surface_at(0.0, 80.0) == ("wet", 0.5)
    assert t.surface_at(40.0, 41.0) == ("wet", 0.5)
    assert t.surface_at(0.0, 0.0) == ("road", 0.0)
    assert t.surface_at(-40.0, 39.0) == ("road", 0.0)
    assert t.surface_at(0.0, 36.0 + 40.0) == ("grass", 0.4)  # inside the circle, beyond the road
    assert t.surface_at(0.0, -5.0) == ("grass", 0.4)
    d = t.to_dict()
    assert d["off_road"] == {"kind": "grass", "mu": 0.4}
    (z,) = d["surfaces"]
    assert set(z) == {"name", "kind", "mu", "polygon"} and z["kind"] == "wet"
    assert all(len(p) == 2 for p in z["polygon"])
    lane = load_track("iso3888_lane_change").to_dict()
    assert lane["surfaces"] == [] and lane["off_road"] is None


def test_a_ring_sector_against_its_radii_and_angles():
    t = circle_track(
        surface=[
            {"name": "r", "kind": "ice", "mu": 0.1, "centre_m": [0, 40], "inner_radius_m": 37, "outer_radius_m": 43},
            {
                "name": "s",
                "kind": "gravel",
                "mu": 0.6,
                "centre_m": [0, 40],
                "inner_radius_m": 30,
                "outer_radius_m": 50,
                "from_deg": -30,
                "to_deg": 30,
            },
        ]
    )
    ring, sector = t.surfaces
    rng = np.random.default_rng(1)
    for r, phi in zip(rng.uniform(0, 60, 400), rng.uniform(-math.pi, math.pi, 400), strict=True):
        x, y = r * math.cos(phi), 40 + r * math.sin(phi)
        deg = math.degrees(phi)
        if min(abs(r - 37), abs(r - 43), abs(r - 30), abs(r - 50)) < 0.05 or abs(abs(deg) - 30) < 0.2:
            continue  # the polygon's chords lie within 1 cm of the arcs
        assert ring.contains(x, y) == (37 < r < 43)
        assert sector.contains(x, y) == (30 < r < 50 and -30 < deg < 30)
        want = "gravel" if sector.contains(x, y) else "ice" if ring.contains(x, y) else "road"
        assert t.surface_at(x, y)[0] == want  # the later zone wins where they overlap


def test_a_concave_polygon():
    ell = [[0, 0], [10, 0], [10, 4], [4, 4], [4, 10], [0, 10]]
    t = circle_track(surface=[{"name": "ell", "kind": "wet", "mu": 0.7, "polygon_m": ell}])
    z = t.surfaces[0]
    assert z.contains(2, 8) and z.contains(8, 2) and z.contains(2, 2)
    assert not z.contains(8, 8) and not z.contains(-1, 2) and not z.contains(11, 2)


RING = {"name": "w", "kind": "wet", "mu": 0.5, "centre_m": [0, 40], "inner_radius_m": 37, "outer_radius_m": 43}
SQUARE = {"name": "q", "kind": "ice", "mu": 0.1, "polygon_m": [[0, 0], [5, 0], [5, 5], [0, 5]]}


@pytest.mark.parametrize(
    "change, words",
    [
        ({"surface": [{**SQUARE, "kind": "mud"}]}, ["surface[0]", "kind = 'mud'", ", ".join(SURFACE_KINDS)]),
        ({"surface": [{**SQUARE, "mu": 2.0}]}, ["surface[0]", "mu = 2.0", f"[{MU_RANGE[0]:g}, {MU_RANGE[1]:g}]"]),
        ({"surface": [{**SQUARE, "mu": 0}]}, ["mu = 0", "[0.01, 1.5]"]),
        ({"surface": [{k: v for k, v in SQUARE.items() if k != "mu"}]}, ["surface[0]", "mu is missing"]),
        ({"surface": [{**SQUARE, "polygon_m": [[0, 0], [1, 1]]}]}, ["polygon_m has 2 points", "at least 3"]),
        ({"surface": [{**SQUARE, "polygon_m": [[0, 0], [1, 1], [2, 2]]}]}, ["polygon_m encloses", "area"]),
        ({"surface": [{**SQUARE, "polygon_m": [[0, 0], [1, "a"], [2, 2]]}]}, ["polygon_m[1]", "[1, 'a']"]),
        ({"surface": [{**SQUARE, **RING, "name": "q"}]}, ["polygon_m and centre_m together"]),
        ({"surface": [{"name": "q", "kind": "ice", "mu": 0.1}]}, ["no shape", "polygon_m", "outer_radius_m"]),
        ({"surface": [{**RING, "inner_radius_m": 43}]}, ["inner_radius_m = 43", "below outer_radius_m = 43"]),
        ({"surface": [{**RING, "centre_m": [0]}]}, ["centre_m = [0]", "one [x, y] point"]),
        ({"surface": [{**RING, "outer_radius_m": -1}]}, ["outer_radius_m = -1"]),
        ({"surface": [{**RING, "from_deg": 0, "to_deg": 400}]}, ["to_deg = 400", "at most 360 beyond"]),
        ({"surface": [{**RING, "from_deg": 10, "to_deg": 5}]}, ["to_deg = 5", "above from_deg = 10"]),
        ({"surface": [{**SQUARE, "radius_m": 3}]}, ["unknown key 'radius_m'"]),
        ({"surface": [SQUARE, SQUARE]}, ["surface[1]", "name = 'q'", "another surface"]),
        ({"surface": [{**SQUARE, "name": ""}]}, ["surface[0]", "name = ''"]),
        ({"surface": {"name": "q"}}, ["surface must be a list"]),
        ({"off_road": {"mu": 0.4, "colour": "green"}}, ["unknown key 'off_road.colour'"]),
        ({"off_road": {"kind": "sand", "mu": 0.4}}, ["off_road", "kind = 'sand'"]),
        ({"off_road": {"mu": 1.6}}, ["off_road", "mu = 1.6", "[0.01, 1.5]"]),
        ({"off_road": 0.4}, ["off_road must be a table"]),
    ],
)
def test_bad_surfaces_get_one_line_naming_field_and_value(change, words):
    with pytest.raises(TrackError) as e:
        circle_track(**change)
    text = str(e.value)
    assert "\n" not in text and text.startswith("circle.toml: ")
    for w in words:
        assert w in text, (w, text)


# ---------------------------------------------------------------------------- the axles


def pose_row(t, x, y, heading_rad, speed, distance):
    row = np.zeros(N_OUTPUTS)
    row[Y.TIME_S] = t
    row[Y.X_M] = x
    row[Y.Y_M] = y
    row[Y.HEADING_DEG] = math.degrees(heading_rad)
    row[Y.VX_MPS] = speed
    row[Y.DISTANCE_M] = distance
    return row


def keeper(track=None, best=None):
    a, b = axle_distances(load_vehicle(None))
    return TrackKeeper(track if track is not None else load_track("skidpad"), a, b, best=best)


def test_each_axle_reads_the_surface_under_it():
    k = keeper()
    a, b = k.a_m, k.b_m
    # CoG 0.2 m of arc before the wet half's edge (east end of the circle, angle 0): the front
    # axle (a ahead) is on the wet half, the rear axle (b behind) on the dry road
    theta = -0.2 / R
    k.update(pose_row(0.0, R * math.cos(theta), R + R * math.sin(theta), theta + math.pi / 2, 10.0, 0.0))
    assert a > 0.2 and b > 0.2
    assert (k.surface_front, k.mu_front) == ("wet", 0.5)
    assert (k.surface_rear, k.mu_rear) == ("road", 0.0)
    assert not k.off_track
    # at the start, pointing straight out of the circle (south), the front axle 0.5 m beyond the
    # road's outer edge (y = -3), the CoG and the rear axle on the road
    k.update(pose_row(1.0, 0.0, -3.5 + a, -math.pi / 2, 10.0, 1.0))
    assert (k.surface_front, k.mu_front) == ("grass", 0.4)
    assert (k.surface_rear, k.mu_rear) == ("road", 0.0)
    assert k.off_track  # one axle's centre beyond the edge


# ---------------------------------------------------------------------------- laps


def circle_rows(laps, every_s=0.002):
    """Rows of a car going round the circle anticlockwise from (0, 0): ``laps`` of (period [s],
    excursion or None), an excursion (from, to) fractions of the lap taking the car out to
    R + 6 m (off the 6 m road) and back. Yields (row, lap index, fraction of the lap)."""
    starts = np.concatenate([[0.0], np.cumsum([p for p, _ in laps])])
    i = 0
    while True:
        t = i * every_s
        j = int(np.searchsorted(starts, t, side="right")) - 1
        if j >= len(laps):
            return
        period, out = laps[j]
        f = (t - starts[j]) / period
        theta = -math.pi / 2 + 2 * math.pi * (j + f)
        r = R
        if out is not None and out[0] < f < out[1]:
            r = R + 6.0 * math.sin(math.pi * (f - out[0]) / (out[1] - out[0]))
        x, y = r * math.cos(theta), R + r * math.sin(theta)
        yield pose_row(t, x, y, theta + math.pi / 2, 2 * math.pi * R / period, 2 * math.pi * R * (j + f)), j, f
        i += 1


def test_off_track_is_flagged_and_invalidates_the_lap_and_best_follows_valid_laps():
    k = keeper(circle_track())
    t1, t2, t3 = 20.0, 22.0, 18.0
    seen = []
    for row, j, f in circle_rows([(t1, None), (t2, None), (t3, (0.3, 0.4)), (t1, None)]):
        k.update(row)
        seen.append((j, f, k.off_track, k.laps.valid))
    book = k.laps
    # a lap ends at the first bookkeeping tick (10 ms) past the line
    assert book.timer.laps == pytest.approx([t1, t2, t3], abs=0.03)
    assert book.laps_valid == [True, True, False]
    assert book.best is not None and book.best.lap_s == pytest.approx(t1, abs=0.03)  # 18 s was off the track
    lap3 = [(f, off, valid) for j, f, off, valid in seen if j == 2 and f > 0.01]
    # r = R + 6 sin(...) passes the edge (R + 3) plus the axles' offset at about f = 0.317 and 0.383
    assert all(off for f, off, _ in lap3 if 0.33 < f < 0.37)
    assert not any(off for f, off, _ in lap3 if f < 0.31 or f > 0.39)
    assert all(valid for f, _, valid in lap3 if f < 0.31)
    assert not any(valid for f, _, valid in lap3 if f > 0.34)
    assert all(valid and not off for j, f, off, valid in seen if j in (0, 1) or (j == 3 and f > 0.01))


def test_delta_and_ghost_against_a_hand_calculation():
    k = keeper(circle_track())
    t1, t2 = 20.0, 22.0
    checked = 0
    for row, j, f in circle_rows([(t1, None), (t2, None)], every_s=0.0101):  # each row a tick
        k.update(row)
        now = float(row[Y.TIME_S])
        if j == 0:
            assert k.laps.delta_s() is None and k.laps.ghost(now) is None  # no best lap yet
            continue
        if f < 0.05:
            continue
        start = k.laps.timer.t_start_s
        assert 0.0 <= start - t1 < 0.0102  # lap 2's clock started at the first tick past the line
        # lap 2 came this far at t1 + f t2 (its clock from start), lap 1 at f t1 (its clock from 0)
        assert k.laps.delta_s() == pytest.approx(f * (t2 - t1) - (start - t1), abs=2e-3)
        lap_t = now - start
        gx, gy, gyaw = k.laps.ghost(now)
        if lap_t > t1:  # lap 1 is over: its ghost waits at the line (where it was seen to end)
            assert math.hypot(gx, gy) < 0.15
            continue
        phi = -math.pi / 2 + 2 * math.pi * lap_t / t1  # lap 1 this long after its start
        assert math.hypot(gx - R * math.cos(phi), gy - R - R * math.sin(phi)) < 0.01
        assert math.remainder(gyaw - phi - math.pi / 2, 2 * math.pi) == pytest.approx(0.0, abs=1e-3)
        checked += 1
    assert checked > 1000


def test_the_best_lap_outlives_the_reset_button():
    k = keeper(circle_track())
    for row, _, _ in circle_rows([(20.0, None), (20.0, None)]):
        k.update(row)
    best = k.laps.best
    assert best is not None
    k.update(pose_row(41.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # distance back to 0: the car was reset
    assert k.laps.timer.laps == [] and k.laps.best is best
    assert k.laps.ghost(41.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)  # the ghost waits at the start


# ---------------------------------------------------------------------------- friction and a_y


def steady_ay(track, seconds=12.0, v=17.0):
    """Constant steering, speed held by the throttle where the tyres allow it; the per-axle
    friction from the track as the drive forwards it. Mean a_y [m/s^2] of the last 4 s, and
    the frictions sent."""
    k = keeper(track)
    sim = Simulator(initial={"vx_mps": v, "gear": 3})
    u = np.zeros(N_INPUTS)
    u[U.CONTACT_KEY] = 1.0
    u[U.GEAR_TYPE_SWITCH] = 1.0
    u[U.AUTOMATIC_GEAR] = 6.0
    u[U.STEERING_WHEEL] = 0.15
    y = np.zeros(N_OUTPUTS)
    sim.outputs_array(u, y)
    ay = []
    sent = set()
    n = int(round(seconds / sim.dt))
    for i in range(n):
        k.update(y)
        u[U.ROAD_FRICTION_FRONT] = k.mu_front
        u[U.ROAD_FRICTION_REAR] = k.mu_rear
        sent.add((k.mu_front, k.mu_rear))
        u[U.THROTTLE_PEDAL] = min(1.0, max(0.0, 0.3 + 0.5 * (v - y[Y.VX_MPS])))
        sim.step_array(u, y)
        if i >= n - int(4.0 / sim.dt):
            ay.append(y[Y.AY_MPS2])
    return float(np.mean(ay)), float(np.std(ay)), sent


def test_a_wet_ring_lowers_the_steady_lateral_acceleration_to_mu_g():
    mu = 0.3
    dry, dry_sd, dry_sent = steady_ay(circle_track(width_m=12.0))
    wet_ring = {
        "name": "wet",
        "kind": "wet",
        "mu": mu,
        "centre_m": [0, 40],
        "inner_radius_m": 10,
        "outer_radius_m": 150,
    }
    wet, wet_sd, wet_sent = steady_ay(circle_track(width_m=12.0, surface=[wet_ring]))
    assert dry_sent == {(0.0, 0.0)} and wet_sent == {(mu, mu)}
    assert dry_sd < 0.05 and wet_sd < 0.05  # steady
    assert dry > 2.0 * mu * G  # the dry circle asks for more than the wet ring can give ...
    assert 0.8 * mu * G < wet <= mu * G  # ... and the wet tyres give at most mu g


# ---------------------------------------------------------------------------- the web process


def request(drive, method, path, body=None):
    host, port = drive.http.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=10)
    headers = {"Content-Type": "application/json", "X-Singletrack-Token": drive.token}
    conn.request(method, path, body=None if body is None else json.dumps(body).encode(), headers=headers)
    r = conn.getresponse()
    data = r.read()
    conn.close()
    return r.status, data


STRAIGHT = """
schema_version = 1
name = "straight"
closed = false
width_m = 8.0
centre_line_m = [[-20.0, 0.0], [400.0, 0.0]]
[start]
x_m = 0.0
y_m = 0.0
heading_deg = 0.0
[off_road]
mu = 0.4
[[surface]]
name = "puddle"
kind = "wet"
mu = 0.55
polygon_m = [[3.0, -4.0], [400.0, -4.0], [400.0, 4.0], [3.0, 4.0]]
"""


@pytest.fixture(scope="module")
def web(tmp_path_factory):
    """A drive on a straight whose road is wet from x = 3 m on, against an internal-clock
    server with a log."""
    tmp = tmp_path_factory.mktemp("surfaces")
    track = tmp / "straight.toml"
    track.write_text(STRAIGHT)
    log = tmp / "drive.csv"
    with server_thread(clock="internal", log=str(log)) as srv:
        d = Drive(DriveConfig(port=0, track=str(track), server=srv.address, device_file=str(tmp / "devices.json")))
        d.start()
        d.srv = srv
        d.log_path = log
        try:
            yield d
        finally:
            d.close()


class Driver:
    """The page: holds the owner stream and posts snapshots."""

    def __init__(self, drive, tab):
        self.drive = drive
        self.tab = tab
        self.sock, self.f, self.hello = open_stream(drive, tab)
        assert self.hello["owner"] is True
        self.seq = 0

    def post(self, keys):
        self.seq += 1
        body = {"tab": self.tab, "seq": self.seq, "keys": keys, "active": True}
        assert request(self.drive, "POST", "/api/controls", body)[0] == 204

    def hold(self, keys, pred, what, timeout_s=30.0):
        """Post ``keys`` at 50 Hz until ``pred()`` holds."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.post(keys)
            if pred():
                return
            time.sleep(0.02)
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")

    def close(self):
        self.f.close()
        self.sock.close()


def test_the_frictions_under_the_axles_are_forwarded_and_pause_freezes_the_car(web):
    s = web.session
    page = Driver(web, "tab-1")
    try:
        wait_until(lambda: s.frame is not None, 30.0, "the first output")
        msg = s.frame_message()
        assert msg["surface_front"] == "road" and msg["paused"] is False and msg["lap_valid"] is True
        assert msg["off_track"] is False and msg["best_lap_s"] is None and msg["delta_s"] is None
        assert msg["ghost"] is None
        cfg = json.loads(request(web, "GET", "/api/config")[1])["track"]
        assert cfg["off_road"] == {"kind": "grass", "mu": 0.4}
        assert cfg["surfaces"][0]["kind"] == "wet" and cfg["surfaces"][0]["polygon"][0] == [3.0, -4.0]
        # drive into the wet: the front axle first, then both
        page.hold(["ArrowUp"], lambda: s.keeper.surface_rear == "wet", "the rear axle on the wet")
        page.hold(["ArrowUp"], lambda: s.frame[Y.VX_MPS] > 8.0, "some speed")
        # pause with the P key (the page sends it with the controls)
        page.post(["ArrowUp", "KeyP"])
        assert s.paused
        wait_until(lambda: s.frame_flags & pr.FLAG_HELD, 10.0, "held outputs")
        t_held, x_held, vx_held = (float(s.frame[i]) for i in (Y.TIME_S, Y.X_M, Y.VX_MPS))
        steps, lost, held = web.srv.stats.steps, web.srv.stats.lost_steps, web.srv.stats.held_ticks
        page.hold(["ArrowUp"], lambda: web.srv.stats.held_ticks > held + 300, "300 held ticks")  # P released
        assert s.paused
        # the page goes quiet (as a hidden tab): the forwarder still holds the server, no watchdog
        wait_until(lambda: web.srv.stats.held_ticks > held + 1500, 30.0, "1200 more held ticks")
        assert web.srv.stats.steps == steps and web.srv.stats.lost_steps == lost
        assert float(s.frame[Y.TIME_S]) == t_held and float(s.frame[Y.X_M]) == x_held
        msg = s.frame_message()
        assert msg["paused"] is True and msg["held"] is True and msg["y"][Y.TIME_S] == t_held
        # resume through the endpoint; the car goes on from where it stood, at its speed
        assert request(web, "POST", "/api/pause", {"tab": "tab-1", "paused": False}) == (200, b'{"paused": false}')
        page.hold(["ArrowUp"], lambda: web.srv.stats.steps > steps + 50, "steps again")
        assert not s.frame_flags & pr.FLAG_HELD
        assert float(s.frame[Y.X_M]) > x_held
        # P again pauses, P again resumes (edges, not the key held)
        page.post([])
        page.post(["KeyP"])
        page.post(["KeyP"])
        assert s.paused
        page.post([])
        page.post(["KeyP"])
        assert not s.paused
        page.hold(["ArrowUp"], lambda: web.srv.stats.steps > steps + 300, "more steps")
    finally:
        page.close()
    wait_until(lambda: s.owner is None, 10.0, "the page to let go")
    assert request(web, "POST", "/api/pause", {"tab": "tab-2", "paused": True})[0] == 409
    assert request(web, "POST", "/api/pause", {"tab": "tab-2", "paused": "yes"})[0] == 400
    n = web.srv.stats.steps
    wait_until(lambda: web.srv.stats.steps > n + 1200, 30.0, "a log flush (every 0.5 s)")
    rows = read_log(web.log_path).segments[-1].data  # the drive's session (the server steps before its init)
    front = rows[:, IN0 + U.ROAD_FRICTION_FRONT]
    rear = rows[:, IN0 + U.ROAD_FRICTION_REAR]
    time_s = rows[:, OUT0 + Y.TIME_S]
    assert {(0.0, 0.0), (0.55, 0.0), (0.55, 0.55)} <= set(zip(front.tolist(), rear.tolist(), strict=True))
    i_front = int(np.argmax(front > 0))
    i_rear = int(np.argmax(rear > 0))
    assert i_front < i_rear  # the front axle reached the wet first
    # no row was stepped during the pause: the log's time goes on one step at a time across it
    dt = np.diff(time_s)
    assert np.allclose(dt, dt[0], rtol=0, atol=1e-9)
    i_held = int(np.argmin(np.abs(time_s - t_held)))
    assert time_s[i_held] == t_held and rows[i_held, OUT0 + Y.VX_MPS] == vx_held
    report = replay(web.log_path)
    assert report.identical, report.first_mismatch


# ---------------------------------------------------------------------------- --ghost LOG


def write_lap_log(path, laps):
    """A drive log whose output rows are the synthetic laps (all the ghost reads of it)."""
    log = open_log(path, {"vehicle": "bmw_e90_320i"}, np.zeros(N_STATE))
    u = np.zeros(N_INPUTS)
    for i, (row, _, _) in enumerate(circle_rows(laps, every_s=0.005)):
        log.row(i * 0.005, i, 0, u, row)
    log.close()


def test_ghost_from_a_drive_log(tmp_path):
    track = load_track("skidpad")
    path = tmp_path / "laps.csv"
    write_lap_log(path, [(21.0, None), (19.0, (0.5, 0.6)), (20.0, None), (5.0, None)])
    best = load_ghost(str(path), track, load_vehicle(None))
    assert best.lap_s == pytest.approx(20.0, abs=0.03)  # 19 s went off the track
    k = keeper(track, best=best)
    x, y, yaw = k.laps.ghost(0.0)
    assert math.hypot(x, y) < 0.1  # the ghost waits at the start line, heading east
    assert yaw == pytest.approx(0.0, abs=0.01)
    x, y, yaw = best.pose_at(5.0)  # a quarter of its lap: the east end of the circle, heading north
    assert (x, y, yaw) == pytest.approx((R, R, math.pi / 2), abs=0.1)


def test_bad_ghost_logs_are_one_line(tmp_path, capsys):
    track = load_track("skidpad")
    vehicle = load_vehicle(None)
    text = tmp_path / "notes.csv"
    text.write_text("hello\n")
    with pytest.raises(DriveError, match=r"^--ghost .*notes.csv: .*not a singletrack realtime log"):
        load_ghost(str(text), track, vehicle)
    with pytest.raises(DriveError, match=r"^--ghost .*missing.csv: .*no such file"):
        load_ghost(str(tmp_path / "missing.csv"), track, vehicle)
    short = tmp_path / "short.csv"
    write_lap_log(short, [(20.0, (0.5, 0.6))])  # one lap, off the track
    with pytest.raises(DriveError, match=r"no complete valid lap of track 'skidpad' in its \d+ rows"):
        load_ghost(str(short), track, vehicle)
    rc = main(["drive", "--ghost", str(text), "--port", "0", "--no-browser", "--device-file", str(tmp_path / "d")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("singletrack: error: --ghost ")


def test_drive_ghost_starts_the_session_with_the_logs_best_lap(tmp_path):
    path = tmp_path / "laps.csv"
    write_lap_log(path, [(21.0, None), (20.0, None), (5.0, None)])
    with server_thread(clock="internal") as srv:
        d = Drive(
            DriveConfig(
                port=0, track="skidpad", server=srv.address, ghost=str(path), device_file=str(tmp_path / "d.json")
            )
        )
        try:
            wait_until(lambda: d.session.frame is not None, 30.0, "the first output")
            msg = d.session.frame_message()
            assert msg["best_lap_s"] == pytest.approx(20.0, abs=0.03)
            # the car has not moved: the ghost waits where its lap began, the first tick past the line
            assert msg["ghost"] == pytest.approx([0.0, 0.0, 0.0], abs=0.1)
            assert msg["delta_s"] is None  # no lap under way
        finally:
            d.close()
