"""Robot odometry from a bag: a nav_msgs/msg/Odometry topic or the tf tree, answering `pose_at(t)`.

The pose of `base_frame` in `odom_frame` (x, y, yaw) over time, on the image frames' clock
(`BagClock`: the same origin, and header stamps or receive times as the images use), kept in
the tracker's PoseHistory (linear interpolation, yaw unwrapped, held outside the samples).

    yaw = atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))      (the z rotation of a unit quaternion)

Where it comes from (`read_bag_odometry`):
- `odom_topic` names an Odometry topic (or "/tf" for the tf tree);
- without it: the bag's one Odometry topic; with several, InputError listing them; with none,
  the tf tree when it links `odom_frame` to `base_frame`; otherwise no odometry (None).
The tf tree: transforms from /tf and /tf_static; the chain from `odom_frame` down to
`base_frame` may pass through other frames (odom -> base_footprint -> base_link). It is sampled
at the stamps of its busiest moving link, every other link interpolated there, and composed in
the plane (a robot on the ground: roll and pitch are dropped).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

from rosbags.highlevel import AnyReaderError

from ..errors import InputError
from ..tracking.odometry import PoseHistory
from .bag_source import REPAIR_HINT, BagClock, header_stamp_ns, open_bag_reader

ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
TF_TOPICS = ("/tf", "/tf_static")
MAX_CHAIN = 6  # links between odom and base; a longer chain is not a robot's odometry


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    """Planar a ⊕ b: pose b given in frame a, expressed in a's parent."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


class BagOdometry(PoseHistory):
    """Poses read once from a bag; `source` says which topic or tf chain gave them."""

    def __init__(self, source: str):
        super().__init__()
        self.source = source

    def summary(self) -> str:
        return f"odometry from {self.source}: {len(self)} samples, {self.skipped_rows} skipped"


@dataclass
class _Link:
    """One tf edge parent -> child: its samples (t, x, y, yaw); static links have one."""

    parent: str
    child: str
    static: bool
    samples: list[tuple[float, float, float, float]]

    def history(self) -> PoseHistory:
        h = PoseHistory()
        for s in self.samples:
            h.push(*s)
        return h


def read_bag_odometry(path: str | os.PathLike, clock: BagClock, *, odom_topic: str | None = None,
                      odom_frame: str = "odom", base_frame: str = "base_link") -> BagOdometry | None:
    """The robot's odometry in the bag at path (module docstring for the choice), or None."""
    reader = open_bag_reader(path)
    try:
        topics = reader.topics
        odometry = sorted(n for n, i in topics.items() if i.msgtype == ODOMETRY_TYPE)
        tf_topics = [n for n in TF_TOPICS if n in topics and topics[n].msgtype == TF_TYPE]
        if odom_topic is not None and odom_topic != "/tf":
            info = topics.get(odom_topic)
            if info is None or info.msgtype != ODOMETRY_TYPE:
                why = "not in the bag" if info is None else f"a {info.msgtype} topic"
                raise InputError(f"bag {path}: odometry topic {odom_topic} is {why} (Odometry topics: "
                                 f"{', '.join(odometry) or 'none'}; or /tf for the tf tree)")
            return _from_odometry(reader, odom_topic, clock)
        if odom_topic is None and len(odometry) > 1:
            raise InputError(f"bag {path} has {len(odometry)} odometry topics ({', '.join(odometry)}): choose one with --odom-topic")
        if odom_topic is None and odometry:
            return _from_odometry(reader, odometry[0], clock)
        result = _from_tf(reader, tf_topics, clock, odom_frame, base_frame) if tf_topics else None
        if result is None and odom_topic == "/tf":
            raise InputError(f"bag {path}: the tf tree ({', '.join(tf_topics) or 'no /tf topic'}) does not link "
                             f"{odom_frame} to {base_frame}")
        return result
    except (AnyReaderError, OSError, ValueError) as exc:
        raise InputError(f"bag {path}: odometry messages are damaged ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__}); "
                         f"{REPAIR_HINT}") from None
    finally:
        reader.close()


def _stamp(clock: BagClock, header_ns: int, log_ns: int) -> float:
    return clock.seconds(log_ns if clock.use_receive_time or header_ns == 0 else header_ns)


def _from_odometry(reader, topic: str, clock: BagClock) -> BagOdometry:
    odo = BagOdometry(topic)
    conns = [c for c in reader.connections if c.topic == topic]
    for conn, log_ns, raw in reader.messages(conns):
        msg = reader.deserialize(raw, conn.msgtype)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        odo.push(_stamp(clock, header_stamp_ns(msg), log_ns), float(p.x), float(p.y), yaw_from_quaternion(q.x, q.y, q.z, q.w))
    if len(odo) == 0:
        raise InputError(f"odometry topic {topic}: no usable message ({odo.skipped_rows} skipped)")
    return odo


def _read_links(reader, tf_topics: list[str], clock: BagClock) -> dict[str, _Link]:
    """child frame -> its link (tf is a tree: one parent per child)."""
    links: dict[str, _Link] = {}
    conns = [c for c in reader.connections if c.topic in tf_topics]
    for conn, log_ns, raw in reader.messages(conns):
        static = conn.topic == "/tf_static"
        for tr in reader.deserialize(raw, conn.msgtype).transforms:
            child, parent = tr.child_frame_id.lstrip("/"), tr.header.frame_id.lstrip("/")
            v, q = tr.transform.translation, tr.transform.rotation
            sample = (_stamp(clock, header_stamp_ns(tr), log_ns), float(v.x), float(v.y), yaw_from_quaternion(q.x, q.y, q.z, q.w))
            link = links.get(child)
            if link is None or link.parent != parent:
                links[child] = link = _Link(parent, child, static, [])
            if static:
                link.samples[:] = [sample]
            else:
                link.samples.append(sample)
    return links


def _from_tf(reader, tf_topics: list[str], clock: BagClock, odom_frame: str, base_frame: str) -> BagOdometry | None:
    links = _read_links(reader, tf_topics, clock)
    chain, frame = [], base_frame
    while frame != odom_frame:
        link = links.get(frame)
        if link is None or len(chain) >= MAX_CHAIN:
            return None
        chain.append(link)
        frame = link.parent
    chain.reverse()  # odom first
    names = " -> ".join([odom_frame] + [link.child for link in chain])
    odo = BagOdometry(f"tf {names}")
    histories = [link.history() for link in chain]
    moving = [link for link in chain if not link.static]
    times = [s[0] for s in max(moving, key=lambda link: len(link.samples)).samples] if moving else [0.0]
    for t in times:
        pose = (0.0, 0.0, 0.0)
        for h in histories:
            p = h.pose_at(t)
            pose = compose(pose, (p.x, p.y, p.yaw))
        odo.push(t, *pose)
    odo.skipped_rows += sum(h.skipped_rows for h in histories)
    return odo
