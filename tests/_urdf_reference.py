"""An independent reading of URDF semantics for the tests (xml.etree and numpy only).

Nothing here uses handmodel, Pinocchio or yourdfpy: joint values from ``<mimic>`` tags
(``q = multiplier * q_master + offset``, composed along chains), forward kinematics
from ``<origin xyz rpy>`` and ``<axis>`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``; a revolute
joint turns its child about its axis in the joint frame), and the potential energy of
the link masses, ``V = -sum_b m_b g . c_b`` [J].
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np


def _vec(text, default=(0.0, 0.0, 0.0)) -> np.ndarray:
    return np.array([float(t) for t in text.split()]) if text else np.array(default, float)


def _rpy(r, p, y) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _axis_angle(axis, angle) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _origin(el) -> np.ndarray:
    T = np.eye(4)
    o = el.find("origin")
    if o is not None:
        T[:3, :3] = _rpy(*_vec(o.get("rpy")))
        T[:3, 3] = _vec(o.get("xyz"))
    return T


class Reference:
    """A URDF read with xml.etree: joints, mimics, masses, forward kinematics."""

    def __init__(self, path_or_text: str | Path, from_string: bool = False) -> None:
        root = ET.fromstring(path_or_text) if from_string else ET.parse(path_or_text).getroot()
        self.joints = {}
        for j in root.findall("joint"):
            axis = j.find("axis")
            mimic = j.find("mimic")
            self.joints[j.get("name")] = {
                "type": j.get("type"),
                "parent": j.find("parent").get("link"),
                "child": j.find("child").get("link"),
                "T": _origin(j),
                "axis": _vec(None if axis is None else axis.get("xyz"), (1.0, 0.0, 0.0)),
                "mimic": None
                if mimic is None
                else (
                    mimic.get("joint"),
                    float(mimic.get("multiplier", 1.0)),
                    float(mimic.get("offset", 0.0)),
                ),
            }
        self.parent_of = {v["child"]: k for k, v in self.joints.items()}
        self.masses = {}
        for link in root.findall("link"):
            inertial = link.find("inertial")
            if inertial is not None and inertial.find("mass") is not None:
                self.masses[link.get("name")] = (
                    float(inertial.find("mass").get("value")),
                    _origin(inertial)[:3, 3],
                )

    def values(self, given: dict[str, float]) -> dict[str, float]:
        """Every joint's value [rad]: a mimic follows its master (recursively), others
        take ``given`` (default 0)."""
        out: dict[str, float] = {}

        def value(name: str, depth: int = 0) -> float:
            if name in out:
                return out[name]
            m = self.joints[name]["mimic"]
            if m is not None and depth < 50:
                v = m[1] * value(m[0], depth + 1) + m[2]
            else:
                v = float(given.get(name, 0.0))
            out[name] = v
            return v

        for name in self.joints:
            value(name)
        return out

    def link_pose(self, link: str, values: dict[str, float]) -> np.ndarray:
        """4x4 placement of ``link`` in the root link's frame."""
        T = np.eye(4)
        while link in self.parent_of:
            name = self.parent_of[link]
            j = self.joints[name]
            M = j["T"].copy()
            if j["type"] in ("revolute", "continuous"):
                R = np.eye(4)
                R[:3, :3] = _axis_angle(j["axis"], values.get(name, 0.0))
                M = M @ R
            T = M @ T
            link = j["parent"]
        return T

    def point(self, link: str, local, values) -> np.ndarray:
        T = self.link_pose(link, values)
        return T[:3, :3] @ np.asarray(local, float) + T[:3, 3]

    def potential(self, values, g) -> float:
        """``-sum_b m_b g . c_b`` [J] over every link with a mass."""
        return -sum(
            m * float(np.asarray(g) @ self.point(link, com, values))
            for link, (m, com) in self.masses.items()
        )
