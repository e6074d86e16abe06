"""ROS logs: bags written by rosbags itself (ROS 2 sqlite3 and MCAP, ROS 1), read back
into a Log, the estimate command on them, and errors that name the culprit."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel import cli, designs
from handmodel.sensing.logs import write_log
from handmodel.sensing.tables import read_table

rosbags = pytest.importorskip("rosbags")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from handmodel.sensing.ros import read_bag  # noqa: E402

MODEL = designs.URDF_DIR / "softhand_finger.toml"
T0 = 1_700_000_000  # [s] bag start
ALPHA = 20.0  # [N/A], the bundled model file's motor


@pytest.fixture(scope="module")
def finger() -> hm.Finger:
    return hm.Finger.from_urdf(designs.URDF_DIR / "softhand_finger.urdf")


def _motion(finger):
    """Joint states at 100 Hz (with a mimic half and a joint of another finger named
    too, in a shuffled order), current at 40 Hz starting a little later."""
    tj = np.arange(60) * 0.01
    q = 0.3 + 0.2 * np.sin(tj[:, None] * np.array([1.0, 2.0, 3.0]))
    tc = 0.015 + np.arange(25) * 0.025
    current = 0.2 + 0.1 * tc  # linear in time: interpolation is exact
    return tj, q, tc, current


def _ns(t: float) -> int:
    """Bag time of ``t`` [s] after the start, in integer nanoseconds."""
    return T0 * 1_000_000_000 + round(t * 1e9)


def _write(kind: str, path, finger, *, header: bool = True):
    tj, q, tc, current = _motion(finger)
    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    Float64 = ts.types["std_msgs/msg/Float64"]
    names = list(finger.coordinate_names)
    order = [2, 0, 1]

    def header_at(t):
        ns = _ns(t) if header else 0
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        if ros1:
            return Header(seq=0, stamp=stamp, frame_id="")
        return Header(stamp=stamp, frame_id="")

    if ros1:
        writer = Writer1(path)
        serialize = ts.serialize_ros1
    else:
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
        serialize = ts.serialize_cdr
    with writer as w:
        cj = w.add_connection("/hand/joint_states", JointState.__msgtype__, typestore=ts)
        cc = w.add_connection("/motor/current", Float64.__msgtype__, typestore=ts)
        events = []
        for s, t in enumerate(tj):
            msg = JointState(
                header=header_at(t),
                name=[names[i] for i in order] + ["other_finger_joint", names[0] + "_mimic"],
                position=np.array([q[s, i] for i in order] + [9.0, q[s, 0]]),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            events.append((t, cj, serialize(msg, JointState.__msgtype__)))
        for t, i in zip(tc, current):
            events.append((t, cc, serialize(Float64(data=float(i)), Float64.__msgtype__)))
        for t, conn, data in sorted(events, key=lambda e: e[0]):
            w.write(conn, _ns(t), data)
    return path


@pytest.mark.parametrize("kind", ["sqlite3", "mcap", "ros1"])
def test_read_bag(kind, tmp_path, finger):
    path = _write(kind, tmp_path / ("b.bag" if kind == "ros1" else "bag"), finger)
    log = read_bag(path, finger, "/hand/joint_states", "/motor/current/data")
    tj, q, tc, _ = _motion(finger)
    keep = (tj >= tc[0]) & (tj <= tc[-1])
    assert log.n_samples == int(keep.sum()) == 58
    np.testing.assert_allclose(log.time, tj[keep] - tj[keep][0], atol=2e-9)
    np.testing.assert_allclose(log.current, 0.2 + 0.1 * tj[keep], atol=1e-12)
    np.testing.assert_allclose(finger.from_relative_angles(log.theta), q[keep], atol=1e-12)
    assert "interpolated" in log.meta["ros_current"]
    assert log.meta["ros_dropped"].startswith("2 ")


def test_bag_time_without_header_stamps(tmp_path, finger):
    """Zero header stamps: the bag's own receive times are used."""
    path = _write("sqlite3", tmp_path / "bag", finger, header=False)
    log = read_bag(path, finger, "/hand/joint_states", "/motor/current/data")
    tj, *_ = _motion(finger)
    np.testing.assert_allclose(np.diff(log.time), np.diff(tj)[: log.n_samples - 1], atol=2e-9)


def test_estimate_command_on_a_bag(tmp_path, finger, capsys):
    """--bag gives the same forces file as the same samples written as a CSV log."""
    path = _write("mcap", tmp_path / "bag", finger)
    out = tmp_path / "forces.csv"
    args = ["estimate", "--model", str(MODEL), "--bag", str(path), "--joints"]
    rc = cli.main(
        [*args, "/hand/joint_states", "--current", "/motor/current/data", "--out", str(out)]
    )
    assert rc == 0, capsys.readouterr().err
    log = read_bag(path, finger, "/hand/joint_states", "/motor/current/data")
    csv = write_log(tmp_path / "same.csv", log)
    ref = tmp_path / "ref.csv"
    assert cli.main(["estimate", "--model", str(MODEL), "--log", str(csv), "--out", str(ref)]) == 0
    a, b = read_table(out), read_table(ref)
    assert a.names == b.names
    assert a.meta["ros_dropped"].startswith("2 ")
    np.testing.assert_allclose(a.data, b.data, rtol=0, atol=1e-12)
    f = a.data[:, a.names.index("force")]
    np.testing.assert_allclose(f, ALPHA * log.current, rtol=1e-12)


@pytest.mark.parametrize(
    "joints, current, match",
    [
        ("/hand/joints", "/motor/current/data", "no such topic.*/hand/joint_states"),
        ("/motor/current", "/motor/current/data", "carries std_msgs/msg/Float64, not"),
        ("/hand/joint_states", "/motor/current/value", "has no field 'value'.*data"),
        ("/hand/joint_states", "/motor/amps/data", "no topic of the bag starts it"),
        ("/hand/joint_states", "/motor/current", "no topic of the bag starts it"),
    ],
)
def test_errors_name_the_culprit(tmp_path, finger, joints, current, match):
    path = _write("sqlite3", tmp_path / "bag", finger)
    with pytest.raises(hm.LogFormatError, match=match):
        read_bag(path, finger, joints, current)


def test_missing_joints_listed(tmp_path, finger):
    path = _write("ros1", tmp_path / "b.bag", finger)
    other = hm.Finger.from_urdf(designs.URDF_DIR / "openhand_finger.urdf")
    with pytest.raises(hm.LogFormatError, match="openhand_finger_proximal_joint"):
        read_bag(path, other, "/hand/joint_states", "/motor/current/data")


def test_missing_bag_and_cli_arguments(tmp_path, finger, capsys):
    with pytest.raises(hm.LogFormatError, match="no such bag"):
        read_bag(tmp_path / "nothing", finger, "/j", "/c/data")
    path = _write("sqlite3", tmp_path / "bag", finger)
    out = tmp_path / "f.csv"
    base = ["estimate", "--model", str(MODEL), "--out", str(out)]
    assert cli.main([*base, "--bag", str(path), "--joints", "/hand/joint_states"]) == 2
    assert "--current" in capsys.readouterr().err
    assert cli.main(base) == 2
    assert "--log FILE" in capsys.readouterr().err
    assert not out.exists()
