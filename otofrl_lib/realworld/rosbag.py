"""ROS 2 bags of the real-world experiment: pedestrians from the leg detector and the robot's odometry.

Reads (and, for tests and synthetic replays, writes) ROS 2 bags with two streams:

- pedestrians, as ``people_msgs/msg/PositionMeasurementArray`` (the ROS ``people`` stack's message: one
  measurement per tracked person, with the tracker's id in ``object_id``), as ``leg_detector_msgs/msg/PersonArray``
  (the ROS 2 leg detector's, which the paper's robot runs: per person a pose, the tracker's ``uint32`` id and
  its own velocity estimate ``vx``, ``vy``) or as ``geometry_msgs/msg/PoseArray`` (positions only, no ids);
- the chassis odometry, as ``nav_msgs/msg/Odometry``.

It uses the pure-Python ``rosbags`` library, so it needs no ROS installation: the standard message types come
from its ROS 2 Humble typestore and the two ``people_msgs`` and two ``leg_detector_msgs`` types, which are not
in it, are registered here from their .msg definitions. A frame keeps the velocities its message carries
(PersonArray's), and ``people_velocities`` uses them rather than finite differences where they are given.
Times are the messages' header stamps in seconds (float64: at Unix-epoch stamps that is ~0.2 µs resolution,
ample for 10 Hz detections).
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from otofrl_lib.sim import libm

POSITION_MEASUREMENT_ARRAY = "people_msgs/msg/PositionMeasurementArray"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
ODOMETRY = "nav_msgs/msg/Odometry"
PERSON_ARRAY = "leg_detector_msgs/msg/PersonArray"
PEOPLE_TYPES = (POSITION_MEASUREMENT_ARRAY, PERSON_ARRAY, POSE_ARRAY)
UINT32_MAX = 2**32 - 1  # PersonArray's ids are uint32

# people_msgs/msg/*.msg of wg-perception/people. `byte` is kept as upstream writes it (ROS 2 reads it as an
# octet; one byte on the wire either way), so the type hash matches the one ROS 2 computes for the package.
_PEOPLE_MSGS = {
    "people_msgs/msg/PositionMeasurement": """
std_msgs/Header header
string name
string object_id
geometry_msgs/Point pos
float64 reliability
float64[9] covariance
byte initialization
""",
    POSITION_MEASUREMENT_ARRAY: """
std_msgs/Header header
people_msgs/PositionMeasurement[] people
float32[] cooccurrence
""",
}
# leg_detector_msgs/msg/*.msg of the ROS 2 leg detector: a tracked person with the tracker's velocity estimate.
_LEG_DETECTOR_MSGS = {
    "leg_detector_msgs/msg/Person": """
geometry_msgs/Pose pose
uint32 id
float32 vx
float32 vy
""",
    PERSON_ARRAY: """
std_msgs/Header header
leg_detector_msgs/Person[] people
""",
}
_CHILD_FRAME = "base_link"


class BagError(ValueError):
    """A bag, topic or message type that this module cannot read or write."""


@dataclass(frozen=True)
class PeopleFrame:
    """The pedestrians of one detector message."""

    time: float  # s
    ids: list[str]  # detector track ids ('' when the message has none, PoseArray)
    position: np.ndarray  # [P, 2] m, in the message's frame
    velocity: np.ndarray | None = None  # [P, 2] m/s, the detector's estimate (PersonArray); None: not in the message

    def __post_init__(self):
        shape = (len(self.ids), 2)
        if self.velocity is not None and np.shape(self.velocity) != shape:
            raise ValueError(
                f"PeopleFrame at {self.time} s: velocity has shape {np.shape(self.velocity)}, expected {shape}"
            )


@dataclass(frozen=True)
class Odometry:
    """The robot's odometry track, in the odometry message's (world) frame."""

    time: np.ndarray  # [K] s
    position: np.ndarray  # [K, 2] m
    yaw: np.ndarray  # [K] rad, from the pose quaternion
    velocity: np.ndarray  # [K, 2] m/s, world-frame linear velocity


@cache
def _typestore() -> Typestore:
    """Humble's standard types plus people_msgs and leg_detector_msgs; built once, since parsing and code
    generation take a while."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for name, text in {**_PEOPLE_MSGS, **_LEG_DETECTOR_MSGS}.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def _seconds(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _rotate(vectors: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate each [K, 2] vector by its angle [K] (counter-clockwise)."""
    cos, sin = libm.cos(angle), libm.sin(angle)
    return np.stack([cos * vectors[:, 0] - sin * vectors[:, 1], sin * vectors[:, 0] + cos * vectors[:, 1]], axis=1)


def _messages(path: str | Path, topic: str, accepted: tuple[str, ...]) -> tuple[str, list[Any]]:
    """The message type of ``topic`` and its deserialised messages, after checking the bag, topic and type."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"no bag at {path}")
    with Reader(path) as reader:
        topics = reader.topics
        if topic not in topics:
            listing = ", ".join(f"{name} ({info.msgtype})" for name, info in topics.items()) or "none"
            raise BagError(f"topic {topic!r} is not in bag {path}; its topics: {listing}")
        msgtype = topics[topic].msgtype
        if msgtype not in accepted:
            raise BagError(f"topic {topic!r} in bag {path} has type {msgtype}; accepted: {', '.join(accepted)}")
        store = _typestore()
        raw = reader.messages(connections=topics[topic].connections)
        return msgtype, [store.deserialize_cdr(data, msgtype) for _, _, data in raw]


def _planar(pairs: list[tuple[float, float]]) -> np.ndarray:  # [P, 2] float64, also for P = 0
    return np.array(pairs, dtype=np.float64).reshape(-1, 2)


def _frame(msgtype: str, msg: Any) -> PeopleFrame:
    """One message as a frame: its people's ids, x and y, and the velocities if the type carries them."""
    time = _seconds(msg.header.stamp)
    if msgtype == POSITION_MEASUREMENT_ARRAY:
        xy = [(person.pos.x, person.pos.y) for person in msg.people]
        return PeopleFrame(time, [person.object_id for person in msg.people], _planar(xy))
    if msgtype == PERSON_ARRAY:
        xy = [(person.pose.position.x, person.pose.position.y) for person in msg.people]
        velocity = _planar([(person.vx, person.vy) for person in msg.people])
        return PeopleFrame(time, [str(person.id) for person in msg.people], _planar(xy), velocity)
    return PeopleFrame(time, [""] * len(msg.poses), _planar([(pose.position.x, pose.position.y) for pose in msg.poses]))


def read_people(path: str | Path, topic: str) -> list[PeopleFrame]:
    """Pedestrian frames of ``topic``, sorted by header stamp (the bag's order is arrival order, which can differ).

    Accepts ``people_msgs/msg/PositionMeasurementArray`` (ids from ``object_id``), ``leg_detector_msgs/msg/PersonArray``
    (ids: the tracker's ``id`` as a decimal string; velocities from ``vx``, ``vy``) and ``geometry_msgs/msg/PoseArray``
    (ids ''). Only x and y are kept: the navigation is planar.
    """
    msgtype, messages = _messages(path, topic, PEOPLE_TYPES)
    return sorted((_frame(msgtype, msg) for msg in messages), key=lambda frame: frame.time)


def read_odometry(path: str | Path, topic: str) -> Odometry:
    """The ``nav_msgs/msg/Odometry`` track of ``topic``, sorted by header stamp.

    The message's twist is in the child (robot) frame; it is rotated by the yaw into the pose's frame so that
    robot and pedestrian velocities share one frame.
    """
    _, messages = _messages(path, topic, (ODOMETRY,))
    time = np.array([_seconds(msg.header.stamp) for msg in messages], dtype=np.float64)  # [K]
    position = np.array([(m.pose.pose.position.x, m.pose.pose.position.y) for m in messages]).reshape(-1, 2)  # [K, 2]
    quat = np.array([(q.x, q.y, q.z, q.w) for q in (m.pose.pose.orientation for m in messages)]).reshape(-1, 4)
    x, y, z, w = quat.T  # [K] each
    yaw = libm.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))  # [K]
    body = np.array([(m.twist.twist.linear.x, m.twist.twist.linear.y) for m in messages]).reshape(-1, 2)  # [K, 2]
    order = np.argsort(time, kind="stable")
    return Odometry(time=time[order], position=position[order], yaw=yaw[order], velocity=_rotate(body, yaw)[order])


def _nearest_pairs(current: np.ndarray, previous: np.ndarray, radius: float) -> list[tuple[int, int]]:
    """Greedy one-to-one matching of [P, 2] to [Q, 2] points: closest pairs first, none farther than radius."""
    distance = np.linalg.norm(current[:, None, :] - previous[None, :, :], axis=-1)  # [P, Q]
    pairs, used_current, used_previous = [], set(), set()
    for flat in np.argsort(distance, axis=None, kind="stable"):
        i, j = (int(index) for index in np.unravel_index(flat, distance.shape))
        if distance[i, j] > radius:
            break
        if i not in used_current and j not in used_previous:
            pairs.append((i, j))
            used_current.add(i)
            used_previous.add(j)
    return pairs


def _matches(previous: PeopleFrame, frame: PeopleFrame, max_speed: float) -> list[tuple[int, int]]:
    """(index in ``frame``, index in ``previous``) of the detections that are the same person: by id where
    they have one, else by nearest neighbour, greedily (closest pairs first, one-to-one), only within
    max_speed · Δt: farther means a different person, as no pedestrian walks faster."""
    dt = frame.time - previous.time
    if dt <= 0:
        raise ValueError(f"frame times must increase; got {previous.time} then {frame.time}")
    previous_index = {track: j for j, track in enumerate(previous.ids) if track}
    pairs = [(i, previous_index[track]) for i, track in enumerate(frame.ids) if track in previous_index]
    anonymous = [i for i, track in enumerate(frame.ids) if not track]
    previous_anonymous = [j for j, track in enumerate(previous.ids) if not track]
    matched = _nearest_pairs(frame.position[anonymous], previous.position[previous_anonymous], max_speed * dt)
    return pairs + [(anonymous[i], previous_anonymous[j]) for i, j in matched]


def people_velocities(frames: list[PeopleFrame], max_speed: float = 2.5) -> list[np.ndarray]:
    """Per-frame [P, 2] pedestrian velocities: the message's own where it gives them (``PeopleFrame.velocity``,
    the tracker's estimate, which a replay should not second-guess), else finite differences of the same
    person's positions.

    A detection matched in the previous frame (``_matches``) gets its displacement since then over Δt;
    one that starts a track (the first frame's, or unmatched) gets its displacement to the next frame,
    if it is matched there (a log is replayed after the fact, so it can look one frame ahead), else 0.
    The rule is ``ethucy.Recording.velocity``'s, so a log of a replay gives the replay's velocities.
    Frames must be in increasing time (as ``read_people`` returns them).
    """
    velocities = [np.full((len(f.ids), 2), np.nan) for f in frames]  # NaN: not yet known
    for k in range(1, len(frames)):
        previous, frame = frames[k - 1], frames[k]
        pairs = _matches(previous, frame, max_speed)
        if pairs:
            current, past = np.array(pairs).T
            step = (frame.position[current] - previous.position[past]) / (frame.time - previous.time)  # [M, 2]
            velocities[k][current] = step
            starts = np.isnan(velocities[k - 1][past, 0])  # matched ahead, not behind: a track's first frame
            velocities[k - 1][past[starts]] = step[starts]
    for velocity in velocities:
        velocity[np.isnan(velocity)] = 0.0  # a track seen in one frame only
    return [v if f.velocity is None else np.array(f.velocity, dtype=np.float64) for f, v in zip(frames, velocities)]


def _header(store: Typestore, time: float, frame_id: str) -> Any:
    sec, nanosec = divmod(round(time * 1e9), 10**9)
    return store.types["std_msgs/msg/Header"](
        stamp=store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id
    )


def _tracker_id(frame: PeopleFrame, track: str) -> int:
    """A frame's id as PersonArray's uint32, or a BagError naming the id and the frame."""
    if not (track.isdecimal() and int(track) <= UINT32_MAX):
        raise BagError(f"{PERSON_ARRAY} ids are uint32; frame at {frame.time} s has id {track!r}")
    return int(track)


def _person_array(store: Typestore, frame: PeopleFrame, header: Any) -> Any:
    """The frame as the leg detector publishes it; its velocities must be given, as the message carries them."""
    t = store.types
    if frame.velocity is None:
        raise BagError(f"{PERSON_ARRAY} carries velocities; frame at {frame.time} s has none (PeopleFrame.velocity)")
    identity = t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    people = [
        t["leg_detector_msgs/msg/Person"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=identity
            ),
            id=_tracker_id(frame, track),
            vx=vx,
            vy=vy,
        )
        for track, (x, y), (vx, vy) in zip(frame.ids, frame.position.tolist(), np.asarray(frame.velocity).tolist())
    ]
    return t[PERSON_ARRAY](header=header, people=people)


def _people_message(store: Typestore, frame: PeopleFrame, people_type: str, frame_id: str) -> Any:
    t = store.types
    header = _header(store, frame.time, frame_id)
    if people_type == PERSON_ARRAY:
        return _person_array(store, frame, header)
    if people_type == POSE_ARRAY:
        identity = t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        poses = [
            t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=identity)
            for x, y in frame.position.tolist()
        ]
        return t[POSE_ARRAY](header=header, poses=poses)
    people = [
        t["people_msgs/msg/PositionMeasurement"](
            header=header,
            name="leg_detector",
            object_id=track,
            pos=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            reliability=1.0,
            covariance=np.zeros(9),
            initialization=0,
        )
        for track, (x, y) in zip(frame.ids, frame.position.tolist())
    ]
    return t[POSITION_MEASUREMENT_ARRAY](header=header, people=people, cooccurrence=np.zeros(0, dtype=np.float32))


def _odometry_messages(store: Typestore, odometry: Odometry, frame_id: str) -> list[Any]:
    """Odometry messages, twist in the child frame as ROS publishes it (the inverse of read_odometry's rotation)."""
    t = store.types
    point, vector = t["geometry_msgs/msg/Point"], t["geometry_msgs/msg/Vector3"]
    body = _rotate(odometry.velocity, -odometry.yaw)  # [K, 2]
    quat_z, quat_w = libm.sin(odometry.yaw / 2), libm.cos(odometry.yaw / 2)  # [K] each, a rotation about z
    rows = zip(odometry.time.tolist(), odometry.position.tolist(), quat_z.tolist(), quat_w.tolist(), body.tolist())
    messages = []
    for time, (x, y), qz, qw, (vx, vy) in rows:
        orientation = t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=qz, w=qw)
        pose = t["geometry_msgs/msg/Pose"](position=point(x=x, y=y, z=0.0), orientation=orientation)
        twist = t["geometry_msgs/msg/Twist"](linear=vector(x=vx, y=vy, z=0.0), angular=vector(x=0.0, y=0.0, z=0.0))
        messages.append(
            t[ODOMETRY](
                header=_header(store, time, frame_id),
                child_frame_id=_CHILD_FRAME,
                pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
            )
        )
    return messages


def write_bag(
    path: str | Path,
    *,
    people: list[PeopleFrame],
    odometry: Odometry,
    people_topic: str = "/people_tracker_measurements",
    odometry_topic: str = "/odom",
    people_type: str = POSITION_MEASUREMENT_ARRAY,
    frame_id: str = "map",
) -> None:
    """Write a ROS 2 bag (sqlite3 storage) with the pedestrian and odometry topics; each message logged at its stamp.

    The bag is built in a temporary directory next to ``path`` (its parents created if need be) and renamed into
    place, so ``path`` never holds a half-written bag; an existing ``path`` is refused rather than overwritten.
    """
    path = Path(path)
    if people_type not in PEOPLE_TYPES:
        raise BagError(f"people_type {people_type!r} is not one of {', '.join(PEOPLE_TYPES)}")
    if path.exists():
        raise BagError(f"{path} exists; not overwriting it")
    store = _typestore()
    streams = [
        (people_topic, people_type, [_people_message(store, frame, people_type, frame_id) for frame in people]),
        (odometry_topic, ODOMETRY, _odometry_messages(store, odometry, frame_id)),
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        bag = staging / path.name  # the storage file is named after the bag directory
        with Writer(bag, version=Writer.VERSION_LATEST) as writer:
            for topic, msgtype, messages in streams:
                connection = writer.add_connection(topic, msgtype, typestore=store)
                for msg in messages:
                    stamp = msg.header.stamp
                    writer.write(connection, stamp.sec * 10**9 + stamp.nanosec, store.serialize_cdr(msg, msgtype))
        bag.rename(path)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
