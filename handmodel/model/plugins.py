"""Vendor synergy plugins read from a URDF (the SoftHand-Plugin, NMMI): ratios and stiffnesses."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from ..description import urdf as _urdf
from ..exceptions import URDFError

# Joint names the SoftHand-Plugin (NMMI) builds from its parameters: "j1".."j4".
_PLUGIN_PARTS = {
    "thumb": ("knuckle", "proximal", "distal"),
    "index": ("knuckle", "proximal", "middle", "distal"),
    "middle": ("knuckle", "proximal", "middle", "distal"),
    "ring": ("knuckle", "proximal", "middle", "distal"),
    "little": ("knuckle", "proximal", "middle", "distal"),
}


# ---------------------------------------------------------------------- plugin block
@dataclass(frozen=True)
class SynergyPlugin:
    """The coupling parameters a simulator plugin block carries (``<gazebo><plugin>``).

    Read from SoftHand-Plugin blocks (``libsofthand_mimic_plugin.so``): per joint
    ``synS_<finger>_j<k>`` synergy ratios [rad per unit of synergy] and ``k_<finger>_j<k>``
    spring stiffnesses [N m/rad], with ``j1`` the knuckle (abduction) and ``j2..j4`` the
    proximal, middle and distal joints (thumb: ``j2, j3`` proximal and distal). The
    plugin springs both halves of a rolling joint toward a synergy reference; here the
    ratio and stiffness are given to the joint called ``<ns>_<finger>_<part>_joint``,
    and its ``*_virtual_joint`` twin, rigidly tied to it, shares them.

    Attributes:
        namespace: The plugin's ``<namespace>``, the prefix of its joint names.
        params: Every numeric tag of the block, by tag name (SI as written: [m], [N m/rad]).
        ratios: ``{joint: synS}`` for the joints the model has.
        stiffness: ``{joint: k}`` [N m/rad] for the joints the model has.
        unmatched: Tags that name a joint the model does not have (the ``palm`` tags of a
            "wide" hand, for instance).
    """

    namespace: str
    params: Mapping[str, float]
    ratios: Mapping[str, float]
    stiffness: Mapping[str, float]
    unmatched: tuple[str, ...] = ()

    @property
    def r_finger(self) -> float | None:
        """Radius of the finger pulleys [m]: the tendon's moment arm on each revolute
        joint, or ``None`` if the block does not say."""
        return self.params.get("r_finger")

    @property
    def R_pulley(self) -> float | None:
        """Radius of the motor pulley [m], or ``None``."""
        return self.params.get("R_pulley")


def read_synergy_plugins(robot: _urdf.RobotDescription) -> tuple[SynergyPlugin, ...]:
    """Every SoftHand-Plugin-style block (one with ``synS_*`` tags) in a loaded URDF.

    Raises:
        URDFError: A tag that should hold a number does not.
    """
    from lxml import etree

    if not robot.xml:
        return ()
    root = etree.fromstring(robot.xml.encode())
    joints = set(robot.joints)
    out = []
    for plugin in root.iter("plugin"):
        tags = {e.tag: (e.text or "").strip() for e in plugin if isinstance(e.tag, str)}
        if not any(t.startswith("synS_") for t in tags):
            continue
        ns = tags.get("namespace", "")
        params = _numeric_params(plugin.get("name"), tags, robot)
        ratios, stiffness, unmatched = _joint_values(ns, params, joints)
        out.append(SynergyPlugin(ns, params, ratios, stiffness, unmatched))
    return tuple(out)


def _numeric_params(name, tags: Mapping[str, str], robot) -> dict[str, float]:
    """The block's numeric tags (``synS_*``, ``k_*``, radii, ``n_param``) as floats."""
    params: dict[str, float] = {}
    for tag, text in tags.items():
        if tag.startswith(("synS_", "k_")) or tag in ("r_finger", "R_pulley", "n_param"):
            try:
                params[tag] = float(text)
            except ValueError:
                raise URDFError(
                    f"plugin {name!r} tag <{tag}> holds {text!r}, not a number",
                    str(robot.path or "<string>"),
                ) from None
    return params


def _joint_values(ns: str, params: Mapping[str, float], joints):
    """``(ratios, stiffness, unmatched)``: the ``synS_*`` and ``k_*`` tags given to the
    joints they name (``<ns>_<finger>_<part>_joint``), and the tags that name none."""
    ratios: dict[str, float] = {}
    stiffness: dict[str, float] = {}
    unmatched: list[str] = []
    for tag, value in params.items():
        m = re.fullmatch(r"(synS|k)_([a-z]+)_j(\d+)", tag)
        if m is None:
            continue
        kind, finger, k = m.group(1), m.group(2), int(m.group(3))
        parts = _PLUGIN_PARTS.get(finger, ())
        joint = f"{ns}_{finger}_{parts[k - 1]}_joint" if 1 <= k <= len(parts) else None
        if joint is None or joint not in joints:
            unmatched.append(tag)
            continue
        (ratios if kind == "synS" else stiffness)[joint] = value
    return ratios, stiffness, tuple(unmatched)
