"""Recording the bridge's topics as a rosbag2 in MCAP storage, and reading one back.

No DDS here: the recorder takes the bridge's own message values (``singletrack.ros2.msgs``)
and serializes them as ROS 2 CDR with ``rosbags`` and the ROS 2 message definitions of its
Jazzy type store, so any rosbag2 / MCAP reader decodes them (docs/ros2.md#recording)."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import Literal

import numpy as np

from .config import Ros2Error

#: What the bag is written with: rosbag2 metadata version and the type store of the definitions.
BAG_VERSION: Literal[8] = 8
STORE = "ros2_jazzy"

#: Bridge topic key -> (ROS 2 topic, ROS 2 type).
BAG_TOPICS = {
    "odom": ("/singletrack/odom", "nav_msgs/msg/Odometry"),
    "tf": ("/tf", "tf2_msgs/msg/TFMessage"),
    "imu": ("/singletrack/imu", "sensor_msgs/msg/Imu"),
    "joint_states": ("/singletrack/joint_states", "sensor_msgs/msg/JointState"),
    "outputs": ("/singletrack/outputs", "std_msgs/msg/Float64MultiArray"),
    "clock": ("/clock", "rosgraph_msgs/msg/Clock"),
    "cockpit": ("/singletrack/cockpit", "std_msgs/msg/Float64MultiArray"),
    "by_wire": ("/singletrack/by_wire", "std_msgs/msg/Float64MultiArray"),
}


def require_rosbags() -> None:
    """Recording and reading need ``rosbags`` (in the ros2 extra): a one-line error without it."""
    try:
        import rosbags  # noqa: F401
    except ImportError:
        raise Ros2Error('bags need rosbags: pip install "singletrack[ros2]"') from None


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores(STORE))


def _ros_type(dds_name: str) -> str:
    """``nav_msgs::msg::dds_::Odometry_`` -> ``nav_msgs/msg/Odometry``."""
    pkg, kind, _dds, name = dds_name.split("::")
    return f"{pkg}/{kind}/{name.rstrip('_')}"


def _is_bag_file(p: Path) -> bool:
    return p.is_file() and (p.name == "metadata.yaml" or p.suffix == ".mcap")


def check_bag_dir(path: str | Path, force: bool = False) -> Path:
    """The bag folder to write: refused when it exists, unless ``force`` and it holds only a
    bag's files (metadata.yaml, *.mcap), which are then removed. Nothing else is ever deleted."""
    require_rosbags()
    p = Path(path)
    if not p.exists():
        if not p.parent.is_dir():
            raise Ros2Error(f"--bag {str(p)!r}: the folder {str(p.parent)!r} does not exist")
        return p
    if not force:
        raise Ros2Error(f"--bag {str(p)!r}: exists; give a new folder, or --force to replace a bag there")
    if not p.is_dir() or not all(_is_bag_file(f) for f in p.iterdir()):
        raise Ros2Error(f"--bag {str(p)!r}: exists and is not a bag (only metadata.yaml and *.mcap): not replaced")
    shutil.rmtree(p)
    return p


class BagRecorder:
    """A rosbag2 (MCAP) of every message the bridge publishes and every command it takes.

    ``record`` is given the bag time stamp [ns]; the messages go to disk in chunks of about
    1 MiB as they come, and ``close`` writes the MCAP index and metadata.yaml."""

    def __init__(self, path: str | Path, force: bool = False):
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = check_bag_dir(path, force)
        self.typestore = _typestore()
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conn = {
            k: self._writer.add_connection(topic, msgtype, typestore=self.typestore)
            for k, (topic, msgtype) in BAG_TOPICS.items()
        }
        self.counts = dict.fromkeys(BAG_TOPICS, 0)

    def _convert(self, value, hint: str = ""):
        """A bridge message value (cyclonedds IdlStruct) as the type store's message object;
        ``hint`` is the type store's annotation of the field (numpy array or list)."""
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            cls = self.typestore.types[_ros_type(type(value).__idl_typename__)]  # type: ignore[attr-defined]
            hints = {f.name: str(f.type) for f in dataclasses.fields(cls)}
            return cls(
                **{f.name: self._convert(getattr(value, f.name), hints[f.name]) for f in dataclasses.fields(value)}
            )
        if "ndarray" in hint:
            if "float64" not in hint:
                raise TypeError(f"no conversion for a {hint} field")
            return np.asarray(value, dtype=np.float64)
        if isinstance(value, list):
            return [self._convert(v) for v in value]
        return value

    def serialize(self, kind: str, msg) -> bytes:
        return bytes(self.typestore.serialize_cdr(self._convert(msg), BAG_TOPICS[kind][1]))

    def record(self, kind: str, msg, t_ns: int) -> None:
        self._writer.write(self._conn[kind], int(t_ns), self.serialize(kind, msg))
        self.counts[kind] += 1

    def close(self) -> None:
        self._writer.close()


def read_bag(path: str | Path):
    """Every message of a bag as (topic, time stamp [ns], decoded message), in time order;
    a one-line Ros2Error where it cannot be read (e.g. a bridge killed before it closed it)."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    require_rosbags()
    p = Path(path)
    if not p.is_dir():
        raise Ros2Error(f"bag {str(p)!r}: no such folder")
    if not (p / "metadata.yaml").is_file():
        raise Ros2Error(
            f"bag {str(p)!r}: no metadata.yaml: the recording was not closed (bridge killed?); "
            "its .mcap holds the messages up to the last full chunk (mcap recover)"
        )
    ts = _typestore()
    try:
        with Reader(p) as reader:
            for conn, t_ns, raw in reader.messages():
                yield conn.topic, t_ns, ts.deserialize_cdr(raw, conn.msgtype)
    except ReaderError as exc:
        raise Ros2Error(f"bag {str(p)!r}: {exc}") from None


def bag_to_log(path: str | Path, out: str | Path) -> int:
    """Write the bag's /singletrack/outputs as a run CSV (the output columns, ``time_s``
    first, one row per message, every digit kept), which ``singletrack cue`` reads; the row count."""
    from ..signals import OUTPUT_NAMES

    topic = BAG_TOPICS["outputs"][0]
    rows = []
    for name, _t, msg in read_bag(path):
        if name != topic:
            continue
        labels = [d.label for d in msg.layout.dim]
        if labels != list(OUTPUT_NAMES):
            raise Ros2Error(f"bag {str(path)!r}: {topic} labels are not this version's output columns")
        rows.append(",".join(repr(float(v)) for v in msg.data))
    if not rows:
        raise Ros2Error(f"bag {str(path)!r}: no {topic} messages")
    Path(out).write_text(",".join(OUTPUT_NAMES) + "\n" + "\n".join(rows) + "\n", encoding="utf-8")
    return len(rows)
