"""Model files: what a URDF cannot say about a finger or a hand, in TOML.

A model file names the URDF and holds the contacts, the tendon transmission, the elastic
parameters, the motor constant and, optionally, an explicit coupling and locked joints.
Every quantity is in SI units (m, N, rad, A, N/m, N/A). Paths are relative to the model
file. Example (the bundled ``urdf/softhand_finger.toml``)::

    [model]
    urdf = "softhand_finger.urdf"      # relative to this file
    name = "softhand_finger"
    gravity = [0.0, 0.0, -9.81]        # [m/s^2] in the base frame, used when a log
                                       # has no base IMU
    # phalanges = ["...", ...]         # optional, base to tip
    # tip = "softhand_finger_tip"      # optional: a link, or [x, y, z] [m]
    # package_dirs = ["meshes"]        # optional, for package:// meshes
    # ignore_mimic = ["joint"]         # optional

    [transmission]
    r = [0.008, 0.008, 0.008]          # [m] generalised force per newton of tendon

    [motor]
    alpha = 20.0                       # [N/A] tendon force per ampere
    offset = 0.0                       # [A] current at zero force

    [elastic]
    type = "softhand_ligament"         # or "linear_spring" (k [N m/rad], q0 [rad])
    k = [230.0, 340.0, 260.0]          # [N/m]
    P = [0.72, 0.51, 0.65]             # [-]
    R = [0.008, 0.008, 0.008]          # [m]
    beta = [0.5236, 0.5236, 0.5236]    # [rad]
    ks = 80.0                          # [1/rad]

    [contacts.softhand_finger_distal_link]   # optional, per phalanx (link frame)
    point = [0.0045, 0.0, 0.0]         # [m]
    direction = [0.0, 0.0, 1.0]

    [coupling]                         # optional: joint = [master, multiplier, offset]
    # some_joint = ["master_joint", 1.0, 0.0]

    [locked]                           # optional: joint = angle [rad]
    # wrist = 0.0

A *whole hand* (:class:`~handmodel.model.hand.Hand`) is described by the same ``[model]`` table
(``urdf``, ``package_dirs``, ``gravity``) plus a ``[hand]`` table; :meth:`ModelFile.hand`
builds it. Example (shaped like ``urdf/soft_hand.toml``)::

    [model]
    urdf = "soft_hand_description/soft_hand.urdf"   # relative to this file
    package_dirs = ["."]               # package:// meshes (fingertips from geometry)

    [hand]                             # present (even empty): the file describes a hand
    # palm = "soft_hand_palm_link"     # optional: keep the fingers leaving this link
    # inputs = ["joint"]               # optional: joints driven per posture, or a
                                       # [hand.inputs] table joint = angle [rad]
    # tips = [0.02, 0.0, 0.0]          # optional: every distal phalanx's tip [m], or a
                                       # [hand.tips] table finger = link | [x, y, z]
    # [hand.phalanges]                 # optional: finger = [links]

    [roles]                            # optional: which couplings are rigid, which the
                                       # synergy (CouplingRoles.from_mapping); default:
                                       # *_mimic, *_virtual_joint rigid to their twin,
                                       # joints matching "synergy" are synergy joints
    synergy_patterns = [".*synergy.*"]
    # rigid_rules = [['(.+)_mimic', '\\1']]  # TOML literal strings: no escapes
    # [roles.rigid]    joint = ["master", multiplier, offset]
    # [roles.synergy]  joint = ratio     (or ["synergy_joint", ratio, offset])

    [masses]                           # optional: link = mass [kg], replacing the URDF's
    soft_hand_index_distal_link = 0.010
    # [com]      link = [x, y, z]      [m], link frame (default: the URDF's)
    # [inertia]  link = [ixx, iyy, izz, ixy, ixz, iyz]  [kg m^2] about the centre of mass
    #            (default: the URDF's tensor scaled by new mass / old mass)

``[locked]`` (joint = angle [rad], synergy joints included), ``[coupling]`` (rigid
couplings added to ``[roles]``) and ``[contacts.<link>]`` (each link assigned to the
finger it belongs to) apply to hands too. ``[roles]`` also applies to a single finger.
"""

from .elastic import ELASTIC_TYPES, elastic_field, elastic_params, elastic_table
from .schema import (
    HandTable,
    ModelFile,
    from_document,
    load,
    load_params,
    loads,
    save_params,
)
from .toml import read_toml, toml_dumps, toml_loads, write_text_atomic, write_toml

__all__ = [
    "ELASTIC_TYPES",
    "HandTable",
    "ModelFile",
    "elastic_field",
    "elastic_params",
    "elastic_table",
    "from_document",
    "load",
    "load_params",
    "loads",
    "read_toml",
    "save_params",
    "toml_dumps",
    "toml_loads",
    "write_text_atomic",
    "write_toml",
]
