"""ROS 2 bag reading and writing (otofrl_lib.realworld.rosbag), on small bags written into tmp_path."""

from __future__ import annotations

import numpy as np
import pytest

from otofrl_lib.realworld.rosbag import (
    PERSON_ARRAY,
    POSE_ARRAY,
    BagError,
    Odometry,
    PeopleFrame,
    people_velocities,
    read_odometry,
    read_people,
    write_bag,
)

DT = 0.1
VELOCITIES = np.array([[1.0, 0.5], [-0.8, 0.2]])  # [2, 2] m/s, two walkers


def _walkers(ids: list[str], frames: int = 4) -> list[PeopleFrame]:
    """Two walkers at constant velocity, far apart so nearest-neighbour matching is unambiguous."""
    start = np.array([[0.0, 0.0], [5.0, 3.0]])
    return [PeopleFrame(time=12.3 + k * DT, ids=list(ids), position=start + VELOCITIES * k * DT) for k in range(frames)]


def _odometry() -> Odometry:
    k = np.arange(5)
    return Odometry(
        time=12.3 + 0.05 * k,
        position=np.stack([0.1 * k, -0.2 * k], axis=1),
        yaw=np.array([-3.0, -1.0, 0.0, 1.5, 3.1]),
        velocity=np.stack([0.3 + 0.1 * k, -0.4 + 0.05 * k], axis=1),
    )


def _assert_people_equal(got: list[PeopleFrame], want: list[PeopleFrame]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert g.time == pytest.approx(w.time, abs=1e-9)
        assert g.ids == w.ids
        np.testing.assert_allclose(g.position, w.position, rtol=0, atol=1e-9)


def _assert_odometry_equal(got: Odometry, want: Odometry) -> None:
    for field in ("time", "position", "yaw", "velocity"):
        np.testing.assert_allclose(getattr(got, field), getattr(want, field), rtol=0, atol=1e-9, err_msg=field)


def test_round_trip_position_measurement_array(tmp_path):
    people, odometry = _walkers(["7", "12"]), _odometry()
    write_bag(tmp_path / "bag", people=people, odometry=odometry)
    _assert_people_equal(read_people(tmp_path / "bag", "/people_tracker_measurements"), people)
    _assert_odometry_equal(read_odometry(tmp_path / "bag", "/odom"), odometry)
    assert not [p for p in tmp_path.iterdir() if p.name != "bag"]  # no staging directory left behind


def test_round_trip_pose_array(tmp_path):
    people, odometry = _walkers(["", ""]), _odometry()
    write_bag(tmp_path / "bag", people=people, odometry=odometry, people_topic="/people", people_type=POSE_ARRAY)
    _assert_people_equal(read_people(tmp_path / "bag", "/people"), people)
    _assert_odometry_equal(read_odometry(tmp_path / "bag", "/odom"), odometry)


def _leg_detector(frames: int = 4) -> list[PeopleFrame]:
    """The walkers as the leg detector reports them: uint32 ids and its own velocity estimates, here not the
    finite differences (half of them), so that a reader falling back to differences would be caught."""
    return [
        PeopleFrame(frame.time, ["0", "4294967295"], frame.position, 0.5 * VELOCITIES)
        for frame in _walkers(["", ""], frames)
    ]


def test_round_trip_person_array(tmp_path):
    people, odometry = _leg_detector(), _odometry()
    write_bag(tmp_path / "bag", people=people, odometry=odometry, people_topic="/people", people_type=PERSON_ARRAY)
    frames = read_people(tmp_path / "bag", "/people")
    _assert_people_equal(frames, people)
    for got in frames:
        np.testing.assert_allclose(got.velocity, 0.5 * VELOCITIES, rtol=1e-7)  # float32 on the wire
    for velocity in people_velocities(frames):
        np.testing.assert_allclose(velocity, 0.5 * VELOCITIES, rtol=1e-7)
    _assert_odometry_equal(read_odometry(tmp_path / "bag", "/odom"), odometry)


def test_person_array_needs_velocities_and_uint32_ids(tmp_path):
    frames = _walkers(["1", "2"])
    with pytest.raises(BagError, match=r"PersonArray carries velocities; frame at 12.3 s has none"):
        write_bag(tmp_path / "a", people=frames, odometry=_odometry(), people_type=PERSON_ARRAY)
    frames = [PeopleFrame(f.time, ["7", "x"], f.position, np.zeros((2, 2))) for f in frames]
    with pytest.raises(BagError, match=r"ids are uint32; frame at 12.3 s has id 'x'"):
        write_bag(tmp_path / "b", people=frames, odometry=_odometry(), people_type=PERSON_ARRAY)
    with pytest.raises(ValueError, match=r"velocity has shape \(1, 2\), expected \(2, 2\)"):
        PeopleFrame(0.0, ["1", "2"], np.zeros((2, 2)), np.zeros((1, 2)))
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_velocities_by_id_with_a_new_track():
    frames = _walkers(["a", "b"])
    # Frame 2 lists the walkers in reverse order (matching is by id, not index) and adds a new track "c",
    # seen in that frame only. The first frame's tracks look one frame ahead.
    last = frames[2]
    frames[2] = PeopleFrame(last.time, ["c", "b", "a"], np.vstack([[9.0, 9.0], last.position[::-1]]))
    velocities = people_velocities(frames)
    np.testing.assert_allclose(velocities[0], VELOCITIES, atol=1e-9)
    np.testing.assert_allclose(velocities[1], VELOCITIES, atol=1e-9)
    np.testing.assert_allclose(velocities[2], np.vstack([[0.0, 0.0], VELOCITIES[::-1]]), atol=1e-9)


def test_velocities_by_nearest_neighbour_with_a_new_track():
    frames = _walkers(["", ""])
    # A newcomer 1 m from everyone appears in frame 2: farther than max_speed * dt = 0.25 m, so it is new.
    last = frames[2]
    frames[2] = PeopleFrame(last.time, ["", "", ""], np.vstack([last.position[::-1], [1.0, -1.0]]))
    velocities = people_velocities(frames)
    np.testing.assert_allclose(velocities[1], VELOCITIES, atol=1e-9)
    np.testing.assert_allclose(velocities[2], np.vstack([VELOCITIES[::-1], [0.0, 0.0]]), atol=1e-9)
    np.testing.assert_allclose(velocities[3], VELOCITIES, atol=1e-9)  # matched back from frame 2's reversed order


def test_missing_topic_names_it_and_lists_the_bag_topics(tmp_path):
    write_bag(tmp_path / "bag", people=_walkers(["1", "2"]), odometry=_odometry())
    with pytest.raises(BagError) as error:
        read_people(tmp_path / "bag", "/tracked_people")
    message = str(error.value)
    assert "/tracked_people" in message
    assert "/odom (nav_msgs/msg/Odometry)" in message
    assert "/people_tracker_measurements (people_msgs/msg/PositionMeasurementArray)" in message


def test_wrong_message_type(tmp_path):
    write_bag(tmp_path / "bag", people=_walkers(["1", "2"]), odometry=_odometry())
    wrong = r"'/people_tracker_measurements'.*PositionMeasurementArray.*accepted: nav_msgs/msg/Odometry"
    with pytest.raises(BagError, match=wrong):
        read_odometry(tmp_path / "bag", "/people_tracker_measurements")
    with pytest.raises(BagError, match="people_type"):
        write_bag(tmp_path / "other", people=[], odometry=_odometry(), people_type="people_msgs/msg/People")
    assert not (tmp_path / "other").exists()


def test_existing_path_is_refused_and_kept(tmp_path):
    target = tmp_path / "bag"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    with pytest.raises(BagError, match="exists"):
        write_bag(target, people=_walkers(["1", "2"]), odometry=_odometry())
    assert [p.name for p in target.iterdir()] == ["keep.txt"]
    assert (target / "keep.txt").read_text() == "mine"


def test_missing_bag_path(tmp_path):
    with pytest.raises(BagError, match="nowhere"):
        read_people(tmp_path / "nowhere", "/people_tracker_measurements")
    with pytest.raises(BagError, match="nowhere"):
        read_odometry(tmp_path / "nowhere", "/odom")
