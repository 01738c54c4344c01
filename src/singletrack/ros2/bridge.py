"""The ROS 2 bridge: a Simulator stepped in real time (or in lockstep) over Cyclone DDS.

Topics, types, frames and QoS: docs/ros2.md. The car is driven through the public
``Simulator`` API only; a command is checked with ``Simulator.outputs_array`` (which
raises on a bad input and advances nothing) before it is ever applied."""

from __future__ import annotations

import logging
import math
import signal
import time
from dataclasses import dataclass, field

import numpy as np

from ..by_wire import ax_low_pass, by_wire_pedals, peak_engine_torque, speed_request
from ..errors import InputError
from ..realtime.clock import LatenessStats, Pacer, reduce_timer_slack
from ..realtime.server import ServerConfig
from ..signals import CLUTCH_LOCKED, INPUT_NAMES, N_OUTPUTS, OUTPUT_NAMES
from ..simulation import Simulator
from . import convert
from .config import DEFAULT_INTERFACE, Ros2Error, cyclone_config

log = logging.getLogger("singletrack.ros2")

#: ROS 2 topic names; DDS names prefix "rt" (topic /x is DDS topic rt/x).
TOPICS = {
    "odom": "/singletrack/odom",
    "tf": "/tf",
    "imu": "/singletrack/imu",
    "joint_states": "/singletrack/joint_states",
    "outputs": "/singletrack/outputs",
    "clock": "/clock",
    "cockpit": "/singletrack/cockpit",
    "by_wire": "/singletrack/by_wire",
}

#: Real time: no valid command for this long starts the UDP server's safe stop.
STALE_S = 0.2
#: Queue depth of every reader and writer (ROS 2's default profile: reliable, volatile, keep last 10).
DEPTH = 10


def dds_topic(ros_name: str) -> str:
    """ROS 2 topic /a/b is the DDS topic rt/a/b."""
    return "rt" + ros_name


@dataclass
class BridgeConfig:
    vehicle: str = "bmw_e90_320i"
    variant: str = "default"
    dt: float = 0.001
    rate_hz: float = 100.0
    lockstep: bool = False
    domain: int = 0
    interface: str = DEFAULT_INTERFACE
    duration: float | None = None  # simulated seconds, then stop
    bag: str | None = None  # record a rosbag2 (MCAP) here (docs/ros2.md#recording)
    bag_force: bool = False  # replace a bag already there

    def check(self) -> None:
        if not (0 < self.rate_hz <= 1.0 / self.dt):
            raise Ros2Error(f"rate = {self.rate_hz!r} Hz: allowed (0, {1.0 / self.dt:g}] (at most one per step)")
        if self.duration is not None and not self.duration >= 0:
            raise Ros2Error(f"duration = {self.duration!r}: must be >= 0 s")


@dataclass
class BridgeStats:
    steps: int = 0
    commands: int = 0  # applied
    bad: int = 0  # dropped: NaN, out of range, unknown label
    refused: int = 0  # dropped: from a node other than the one in command
    published: int = 0  # publish rounds (one message on each output topic)
    stale_events: int = 0
    stale_steps: int = 0
    last_error: str = ""
    by_topic: dict = field(default_factory=lambda: {"cockpit": 0, "by_wire": 0})


class ByWire:
    """The by-wire request held between commands and the state of the controller that turns
    it into pedals at every physics step: the gym's by-wire controller (singletrack.by_wire),
    called the way its kernel calls it, on the outputs row of the step before."""

    _AX, _VX, _GEAR, _CLUTCH = (OUTPUT_NAMES.index(n) for n in ("ax_mps2", "vx_mps", "gear", "clutch_state"))
    _THR, _BRK = (INPUT_NAMES.index(n) for n in ("throttle_pedal", "brake_pedal"))

    def __init__(self, sim: Simulator):
        self.p, self.dt = sim.p, sim.dt
        self.g = float(sim.vehicle.get("environment.gravity_mps2"))
        self.t_peak = peak_engine_torque(sim.p, sim.tab)
        self.active = False  # a by-wire command came last (a cockpit command hands the pedals back)
        self.request = 0.0  # [m/s^2]
        self.speed: float | None = None  # a speed command [m/s]: the request follows from it at every step
        self.reset()

    def reset(self) -> None:
        """Forget the filter and the integral (the gym does so at a reset; here: after a safe stop)."""
        self.ax_filtered = 0.0
        self.integral = 0.0

    def command(self, request: tuple[str, float]) -> None:
        """Take an ("acceleration", m/s^2) or ("speed", m/s) request (convert.by_wire_inputs)."""
        kind, value = request
        if kind == "speed":
            self.speed = value
        else:
            self.speed, self.request = None, value

    def pedals(self, y, u) -> None:
        """Throttle and brake of ``u`` from the request and the outputs row ``y``."""
        if self.speed is not None:
            self.request = speed_request(self.speed, y[self._VX], self.g)
        self.ax_filtered = ax_low_pass(self.ax_filtered, y[self._AX], self.dt)
        thr, brk, self.integral = by_wire_pedals(
            self.p,
            self.t_peak,
            self.request,
            self.ax_filtered,
            y[self._VX],
            int(y[self._GEAR]),
            y[self._CLUTCH] == CLUTCH_LOCKED,
            self.integral,
            self.dt,
        )
        u[self._THR] = thr
        u[self._BRK] = brk


class Bridge:
    """Owns the Simulator and the DDS entities; ``run()`` until the duration or a signal."""

    def __init__(self, cfg: BridgeConfig):
        cfg.check()
        self.cfg = cfg
        self.sim = Simulator(cfg.vehicle, dt=cfg.dt, variant=cfg.variant)
        self.dt = self.sim.dt
        self.g = float(self.sim.vehicle.get("environment.gravity_mps2"))
        self.delta_max = math.radians(float(self.sim.vehicle.get("steering.max_road_wheel_angle_deg")))
        self.stats = BridgeStats()
        self._u = self.sim.inputs
        self._y = self.sim.outputs_array(self._u, np.zeros(N_OUTPUTS))  # what the by-wire controller sees first
        self._scratch = np.zeros(N_OUTPUTS)
        self.by_wire = ByWire(self.sim)
        self._stop = False
        self._owner = None  # the DDS participant (ROS 2 node) in command: the first to send a valid command
        self._owner_silent = False  # real time: no valid command from it for STALE_S (it may be replaced)
        self._node_of: dict[int, object] = {}  # writer handle -> its participant key
        self._stamp_offset = 0.0  # lockstep: sim time; real time: wall time at start
        self.lateness: LatenessStats | None = None  # real time: the wake-ups' lateness
        self.bag = None
        if cfg.bag is not None:
            from .bag import BagRecorder

            self.bag = BagRecorder(cfg.bag, cfg.bag_force)
        try:
            self._open_dds()
        except BaseException:
            self.close_bag()
            raise

    # ------------------------------------------------------------------ DDS
    def _open_dds(self) -> None:
        from cyclonedds.core import Policy, Qos
        from cyclonedds.domain import Domain, DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        from cyclonedds.util import duration

        from . import msgs

        self.msgs = msgs
        self._domain = Domain(self.cfg.domain, cyclone_config(self.cfg.interface))
        dp = DomainParticipant(self.cfg.domain)
        self.participant = dp
        qos = Qos(
            Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)), Policy.History.KeepLast(DEPTH)
        )
        kinds = {
            "odom": msgs.Odometry,
            "tf": msgs.TFMessage,
            "imu": msgs.Imu,
            "joint_states": msgs.JointState,
            "outputs": msgs.Float64MultiArray,
            "clock": msgs.Clock,
        }
        self.writers = {k: DataWriter(dp, Topic(dp, dds_topic(TOPICS[k]), t), qos=qos) for k, t in kinds.items()}
        self.readers = {
            k: DataReader(dp, Topic(dp, dds_topic(TOPICS[k]), msgs.Float64MultiArray), qos=qos)
            for k in ("cockpit", "by_wire")
        }

    # ------------------------------------------------------------------ commands
    def _node(self, kind: str, handle: int):
        """The participant key (one per ROS 2 node) of the writer ``handle`` of a command topic."""
        if handle not in self._node_of:
            ep = self.readers[kind].get_matched_publication_data(handle)
            if ep is None:  # not (or no longer) matched: no node to name
                return handle
            self._node_of[handle] = ep.participant_key
        return self._node_of[handle]

    def _owner_present(self) -> bool:
        """Whether the node in command may still command: in real time it has not been silent
        for STALE_S, and in both modes one of its writers is still matched."""
        if self._owner is None or self._owner_silent:
            return False
        return any(
            self._node(kind, h) == self._owner
            for kind, reader in self.readers.items()
            for h in reader.get_matched_publications()
        )

    def _apply(self, kind: str, msg) -> bool:
        """Check one command and make it the inputs; a bad one, or one from a node other than the
        one in command, is counted and dropped (and recorded all the same, stamped with the
        bridge's time when it is taken up)."""
        if self.bag is not None:
            self.bag.record(kind, msg, round((self.sim.time_s + self._stamp_offset) * 1e9))
        info = getattr(msg, "sample_info", None)
        node = None if info is None else self._node(kind, info.publication_handle)
        if self._owner is not None and node != self._owner and self._owner_present():
            if self.stats.refused == 0:
                log.warning(
                    "/singletrack/%s: a second node sends commands: refused while the first is in command", kind
                )
            self.stats.refused += 1
            return False
        labels = [d.label for d in msg.layout.dim]
        data = list(msg.data)
        try:
            request = None
            if kind == "cockpit":
                u = convert.cockpit_inputs(self._u, labels, data)
            else:
                u, request = convert.by_wire_inputs(self._u, labels, data, self.delta_max, self.g)
            self.sim.outputs_array(u, self._scratch)  # raises InputError on a value out of range
        except (convert.CommandError, InputError) as exc:
            self.stats.bad += 1
            if self.stats.last_error != str(exc):
                log.warning("/singletrack/%s: dropped (%s)", kind, exc)
            self.stats.last_error = str(exc)
            return False
        self._u = u
        self._owner, self._owner_silent = node, False
        self.by_wire.active = kind == "by_wire"
        if request is not None:
            self.by_wire.command(request)
        self.stats.commands += 1
        self.stats.by_topic[kind] += 1
        return True

    def _take(self):
        """The command samples waiting, cockpit first, in arrival order per topic."""
        out = []
        for kind, reader in self.readers.items():
            for s in reader.take(N=64):
                if isinstance(s, self.msgs.Float64MultiArray):
                    out.append((kind, s))
        return out

    # ------------------------------------------------------------------ publishing
    def _publish(self, y, with_clock: bool) -> None:
        for kind, msg in self.messages(y, with_clock):
            self.writers[kind].write(msg)
            if self.bag is not None:
                self.bag.record(kind, msg, round((y[0] + self._stamp_offset) * 1e9))
        self.stats.published += 1

    def messages(self, y, with_clock: bool) -> list:
        """(topic key, message) of one publish round of the outputs row ``y``."""
        m = self.msgs
        sec, nsec = convert.stamp(y[0] + self._stamp_offset)
        (px, py, pz), (qx, qy, qz, qw) = convert.pose(y)
        (vx, vy, vz), (wx, wy, wz) = convert.twist(y)
        quat = m.Quaternion(qx, qy, qz, qw)
        omega = m.Vector3(wx, wy, wz)
        odom = m.Odometry(
            header=m.Header(m.Time(sec, nsec), "odom"),
            child_frame_id="base_link",
            pose=m.PoseWithCovariance(pose=m.Pose(m.Point(px, py, pz), quat)),
            twist=m.TwistWithCovariance(twist=m.Twist(m.Vector3(vx, vy, vz), omega)),
        )
        ax, ay, az = convert.specific_force(y, self.g)
        imu = m.Imu(
            header=m.Header(m.Time(sec, nsec), "base_link"),
            orientation=quat,
            angular_velocity=omega,
            linear_acceleration=m.Vector3(ax, ay, az),
        )
        joints = m.JointState(
            header=m.Header(m.Time(sec, nsec), "base_link"),
            name=list(convert.JOINT_NAMES),
            velocity=convert.joint_speeds(y),
        )
        tf = m.TFMessage(
            [
                m.TransformStamped(
                    header=m.Header(m.Time(sec, nsec), "odom"),
                    child_frame_id="base_link",
                    transform=m.Transform(m.Vector3(px, py, pz), quat),
                )
            ]
        )
        out = [
            ("odom", odom),
            ("tf", tf),
            ("imu", imu),
            ("joint_states", joints),
            ("outputs", m.labelled(dict(zip(OUTPUT_NAMES, y.tolist(), strict=True)))),
        ]
        if with_clock:
            out.append(("clock", m.Clock(m.Time(sec, nsec))))
        return out

    # ------------------------------------------------------------------ loops
    def _max_steps(self) -> int | None:
        return None if self.cfg.duration is None else round(self.cfg.duration / self.dt)

    def stop(self, *_args) -> None:
        self._stop = True

    def run(self) -> dict:
        if self.cfg.lockstep:
            self._run_lockstep()
        else:
            self._run_realtime()
        return self.summary()

    def _run_lockstep(self) -> None:
        """One step per valid command; the outputs and /clock after every step."""
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
        from cyclonedds.util import duration

        ws = WaitSet(self.participant)
        for r in self.readers.values():
            ws.attach(ReadCondition(r, SampleState.Any | ViewState.Any | InstanceState.Any))
        limit = self._max_steps()
        self._stamp_offset = 0.0
        while not self._stop and (limit is None or self.stats.steps < limit):
            ws.wait(duration(milliseconds=100))
            for kind, msg in self._take():
                if limit is not None and self.stats.steps >= limit:
                    break
                if self._apply(kind, msg):
                    if self.by_wire.active:
                        self.by_wire.pedals(self._y, self._u)
                    self.sim.step_array(self._u, self._y)
                    self.stats.steps += 1
                    self._publish(self._y, with_clock=True)

    def _run_realtime(self) -> None:
        """Steps at 1/dt against the wall clock, outputs at the rate, safe stop when stale."""
        reduce_timer_slack()
        ramp, hold = ServerConfig.brake_ramp_per_s, ServerConfig.brake_hold
        every = max(1, round(1.0 / (self.cfg.rate_hz * self.dt)))
        limit = self._max_steps()
        i_thr, i_brk, i_clu = (INPUT_NAMES.index(n) for n in ("throttle_pedal", "brake_pedal", "clutch_pedal"))
        pacer = Pacer(self.dt)
        self.lateness = late = LatenessStats(self.dt)
        self._stamp_offset = time.time()
        last_valid = -math.inf  # the car is held until the first command
        stale, stale_k, brake0 = False, 0, 0.0
        k = 0
        applied = self._u.copy()
        while not self._stop and (limit is None or k < limit):
            late.add(pacer.wait(k))
            for kind, msg in self._take():
                if self._apply(kind, msg):
                    last_valid = pacer.clock()
            if pacer.clock() - last_valid > STALE_S:
                self._owner_silent = True
                if not stale:
                    stale, stale_k, brake0 = True, k, float(self._u[i_brk])
                    self.by_wire.reset()
                    self.stats.stale_events += 1
                    if last_valid > -math.inf:
                        log.warning("no valid command for %.0f ms: safe stop", STALE_S * 1e3)
                applied[:] = self._u
                applied[i_thr] = 0.0
                applied[i_clu] = 1.0
                applied[i_brk] = min(max(hold, brake0), brake0 + ramp * (k - stale_k) * self.dt)
                self.stats.stale_steps += 1
            else:
                stale = False
                if self.by_wire.active:
                    self.by_wire.pedals(self._y, self._u)
                applied[:] = self._u
            self.sim.step_array(applied, self._y)
            if k % every == 0:
                self._publish(self._y, with_clock=False)
            k += 1
            self.stats.steps = k

    def summary(self) -> dict:
        s = self.stats
        return {
            "steps": s.steps,
            "sim_time_s": self.sim.time_s,
            "commands": s.commands,
            "bad": s.bad,
            "refused": s.refused,
            "last_error": s.last_error,
            "published": s.published,
            "stale_events": s.stale_events,
            "stale_steps": s.stale_steps,
            "by_topic": dict(s.by_topic),
            "lateness": None if self.lateness is None else self.lateness.summary(),
        }

    def close(self) -> None:
        """Let the subscribers have the last samples (reliable; one second for all writers
        together, not one each: a subscriber that left never acknowledges), then let the
        entities go."""
        from cyclonedds.util import duration

        deadline = time.monotonic() + ACK_WAIT_S
        for w in self.writers.values():
            try:
                w.wait_for_acks(duration(seconds=max(deadline - time.monotonic(), 0.0)))
            except Exception:  # noqa: BLE001 - a subscriber gone is no reason to fail the exit
                pass
        self.participant = None
        self.writers.clear()
        self.readers.clear()
        self.close_bag()

    def close_bag(self) -> None:
        """Write the bag's index and metadata.yaml: what makes it readable."""
        if self.bag is not None:
            self.bag.close()
            self.bag = None


#: How long a stopping bridge waits, in all, for its subscribers to acknowledge the last samples.
ACK_WAIT_S = 1.0


def run_bridge(cfg: BridgeConfig) -> dict:
    """Run until the duration or SIGINT/SIGTERM, which stop it cleanly (also while it
    hands the last samples over), and return the summary."""
    bridge = Bridge(cfg)
    old = {s: signal.signal(s, bridge.stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return bridge.run()
    finally:
        bridge.close()
        for s, h in old.items():
            signal.signal(s, h)
