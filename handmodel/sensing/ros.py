"""ROS logs: joint angles and motor current from ROS 2 and ROS 1 bags (``rosbags``).

:func:`read_bag` reads a ROS 2 bag (a rosbag2 folder with ``metadata.yaml``, sqlite3 or
MCAP storage) or a ROS 1 ``.bag`` file with the ``rosbags`` library (the ``ros`` extra)
and returns a :class:`~handmodel.sensing.logs.Log`:

* **angles**: a ``sensor_msgs/msg/JointState`` topic. Its ``name`` entries are matched
  to the finger's coordinates (:attr:`Finger.coordinate_names`, the independent joints,
  the half angle of a rolling joint); other names (mimic halves, other fingers) are
  ignored. ``position`` [rad] is read per name each message, so the order may change
  between messages. The log holds the relative phalanx angles
  (:meth:`Finger.relative_angles`) as encoder columns.
* **current**: ``TOPIC/FIELD``, a numeric field of any message type, e.g.
  ``/motor/current/data`` (``std_msgs/msg/Float64``) or ``/motor_state/effort/0``
  (an array element by index); in amperes [A].
* **time**: each message's ``header.stamp`` if it has a header with a non-zero stamp,
  else the time the bag recorded it. The current is interpolated linearly onto the
  joint-state stamps; joint states outside the current's time span are dropped (not
  extrapolated; the log's ``meta`` says how many). Times start at 0 at the first
  joint state kept (``meta["ros_start"]``: that stamp [s]).

Every problem (missing file or topic, wrong message type, a joint or field not found)
raises :class:`~handmodel.exceptions.LogFormatError` naming the bag and the culprit.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import LogFormatError, OptionalDependencyError
from .logs import Log

__all__ = ["JOINT_STATE", "read_bag", "split_field"]

#: The message type of the angles topic (ROS 2 spelling; a ROS 1 bag's
#: ``sensor_msgs/JointState`` is read under the same name).
JOINT_STATE = "sensor_msgs/msg/JointState"


def _reader(path: Path):
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:
        raise OptionalDependencyError("rosbags", "ros", "reading ROS bags") from e
    if not path.exists():
        raise LogFormatError("no such bag (a rosbag2 folder or a ROS 1 .bag file)", str(path))
    try:
        return AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    except Exception as e:  # rosbags raises its own error types per format
        raise LogFormatError(f"not a readable ROS bag: {e}", str(path)) from e


def split_field(spec: str, topics) -> tuple[str, list[str]]:
    """Split ``TOPIC/FIELD`` at the longest prefix that is one of ``topics``.

    Returns:
        The topic and the field path (attribute names and integer indices).

    Raises:
        LogFormatError: No topic of the bag prefixes ``spec``, or no field is given.
    """
    matches = [t for t in topics if spec.startswith(t.rstrip("/") + "/")]
    if not matches:
        raise LogFormatError(
            f"--current {spec!r}: no topic of the bag starts it; give TOPIC/FIELD with "
            f"TOPIC one of {sorted(topics)}",
            column=spec,
        )
    topic = max(matches, key=len)
    rest = spec[len(topic.rstrip("/")) + 1 :]
    parts = [p for p in rest.replace(".", "/").split("/") if p]
    if not parts:
        raise LogFormatError(f"--current {spec!r} names no field of {topic}", column=spec)
    return topic, parts


def _field(msg, parts: list[str], spec: str, where: str) -> float:
    value: Any = msg
    for p in parts:
        if p.isdigit() and not hasattr(value, p):
            try:
                value = value[int(p)]
            except (IndexError, TypeError, KeyError):
                raise LogFormatError(
                    f"field {spec!r}: index {p} is out of range (length "
                    f"{len(value) if hasattr(value, '__len__') else 'none'})",
                    where,
                    spec,
                ) from None
            continue
        if not hasattr(value, p):
            fields = getattr(value, "__dataclass_fields__", None) or [
                a for a in dir(value) if not a.startswith("_")
            ]
            raise LogFormatError(
                f"field {spec!r}: {type(value).__name__} has no field {p!r}; its fields: "
                + ", ".join(fields),
                where,
                spec,
            )
        value = getattr(value, p)
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise LogFormatError(
            f"field {spec!r} is not a number (a {type(value).__name__})", where, spec
        ) from None
    return out


def _stamp(msg, bag_time_ns: int) -> int:
    """The message's time [ns], an integer (a float of seconds since 1970 keeps only
    0.2 us)."""
    header = getattr(msg, "header", None)
    st = getattr(header, "stamp", None)
    if st is not None:
        ns = int(getattr(st, "sec", 0)) * 1_000_000_000 + int(getattr(st, "nanosec", 0))
        if ns:
            return ns
    return int(bag_time_ns)


def _connection(reader, topic: str, where: str, flag: str):
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        raise LogFormatError(
            f"{flag} {topic!r}: no such topic in the bag; its topics: "
            + ", ".join(sorted(reader.topics)),
            where,
            topic,
        )
    return conns


def read_bag(path: str | os.PathLike, finger, joints: str, current: str) -> Log:
    """Read joint angles and motor current from a ROS bag.

    Args:
        path: A rosbag2 folder (sqlite3 or MCAP) or a ROS 1 ``.bag`` file.
        finger: The :class:`~handmodel.model.finger.Finger` whose coordinates the
            joint states must name.
        joints: The ``sensor_msgs/msg/JointState`` topic.
        current: ``TOPIC/FIELD`` of the motor current [A].

    Raises:
        OptionalDependencyError: ``rosbags`` is not installed (``handmodel[ros]``).
        LogFormatError: A missing bag, topic, joint or field, a wrong message type, or
            no overlap in time between the two topics.
    """
    p = Path(path)
    where = str(p)
    reader = _reader(p)
    try:
        reader.open()
    except Exception as e:
        raise LogFormatError(f"not a readable ROS bag: {e}", where) from e
    try:
        jconns = _connection(reader, joints, where, "--joints")
        wrong = [
            c.msgtype
            for c in jconns
            if c.msgtype.replace("/msg/", "/") != JOINT_STATE.replace("/msg/", "/")
        ]
        if wrong:
            raise LogFormatError(
                f"--joints {joints!r} carries {wrong[0]}, not {JOINT_STATE}", where, joints
            )
        ctopic, parts = split_field(current, reader.topics)
        cconns = _connection(reader, ctopic, where, "--current")
        names = list(finger.coordinate_names)
        t_j: list[int] = []
        q: list[list[float]] = []
        for conn, t_ns, raw in reader.messages(connections=jconns):
            msg = reader.deserialize(raw, conn.msgtype)
            index = {n: i for i, n in enumerate(msg.name)}
            missing = [n for n in names if n not in index]
            if missing:
                raise LogFormatError(
                    f"--joints {joints!r}: message {len(t_j) + 1} lacks the finger's "
                    f"joint(s) {missing}; it names {list(msg.name)}",
                    where,
                    joints,
                    len(t_j) + 1,
                )
            pos = np.asarray(msg.position, float)
            if len(pos) != len(msg.name):
                raise LogFormatError(
                    f"--joints {joints!r}: message {len(t_j) + 1} has {len(msg.name)} names "
                    f"and {len(pos)} positions",
                    where,
                    joints,
                    len(t_j) + 1,
                )
            t_j.append(_stamp(msg, t_ns))
            q.append([pos[index[n]] for n in names])
        t_c, i_c = [], []
        for conn, t_ns, raw in reader.messages(connections=cconns):
            msg = reader.deserialize(raw, conn.msgtype)
            t_c.append(_stamp(msg, t_ns))
            i_c.append(_field(msg, parts, current, where))
    finally:
        reader.close()
    return _aligned(where, joints, current, finger, t_j, q, t_c, i_c)


def _aligned(where, joints, current, finger, t_j, q, t_c, i_c) -> Log:
    """The log on the joint-state stamps, the current interpolated onto them."""
    if not t_j:
        raise LogFormatError(f"--joints {joints!r} has no messages", where, joints)
    if len(t_c) < 2:
        raise LogFormatError(
            f"--current {current!r} has {len(t_c)} message(s); interpolation needs 2",
            where,
            current,
        )
    origin = min(t_j[0], min(t_c))  # [ns]; differences in integers, then seconds
    tj = (np.asarray(t_j, np.int64) - origin) * 1e-9
    qa = np.asarray(q, float)
    tc = (np.asarray(t_c, np.int64) - origin) * 1e-9
    order = np.argsort(tc, kind="stable")
    tc, ic = tc[order], np.asarray(i_c)[order]
    keep = (tj >= tc[0]) & (tj <= tc[-1])
    if not keep.any():
        raise LogFormatError(
            f"--joints {joints!r} ({tj.min():.6f} to {tj.max():.6f} s) and --current "
            f"{current!r} ({tc[0]:.6f} to {tc[-1]:.6f} s, from the first message) do not "
            "overlap in time",
            where,
        )
    t0 = float(tj[keep][0])
    start = (origin + round(t0 * 1e9)) * 1e-9
    meta = {
        "source": "ROS bag",
        "ros_joints": joints,
        "ros_current": f"{current} [A], interpolated linearly onto the joint-state stamps",
        "ros_start": f"{start:.9f}",
        "ros_dropped": f"{int((~keep).sum())} joint states outside the current's time span",
    }
    return Log(
        time=tj[keep] - t0,
        current=np.interp(tj[keep], tc, ic),
        theta=np.asarray(finger.relative_angles(qa[keep]), float),
        path=where,
        meta=meta,
    )
