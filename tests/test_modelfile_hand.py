"""Model files that describe a whole hand: [hand], [roles], [masses], [com], [inertia].

The published SoftHand URDF is read from ../shared/hands (skipped where absent); the
single-finger format is checked against the bundled urdf/softhand_finger.toml."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import HANDS, ROOT, requires_hands

import handmodel as hm
from handmodel import modelfile
from handmodel.cli import info as _cli
from handmodel.model.hand import Hand
from handmodel.model.roles import CouplingRoles
from handmodel.modelfile.toml import toml_loads

SOFT_HAND = HANDS / "soft_hand_description" / "soft_hand.urdf"
FINGER_TOML = ROOT / "urdf" / "softhand_finger.toml"
G = (0.0, 0.0, -9.81)


def _rel(target: Path, folder: Path) -> str:
    return Path(os.path.relpath(target, folder)).as_posix()


def _write(folder: Path, body: str, name: str = "hand.toml") -> Path:
    """A model file for soft_hand.urdf in ``folder``, paths relative to it."""
    head = (
        "[model]\n"
        f'urdf = "{_rel(SOFT_HAND, folder)}"\n'
        'name = "soft_hand"\n'
        f'package_dirs = ["{_rel(HANDS, folder)}"]\n'
    )
    path = folder / name
    path.write_text(head + body, encoding="utf-8")
    return path


def _urdf_masses() -> dict[str, float]:
    """Every positive link mass as the URDF text states it (read with lxml, not the
    library)."""
    from lxml import etree

    root = etree.parse(str(SOFT_HAND)).getroot()
    out = {}
    for link in root.findall("link"):
        m = link.find("inertial/mass")
        if m is not None and float(m.get("value")) > 0:
            out[link.get("name")] = float(m.get("value"))
    return out


@pytest.fixture(scope="module")
def reference() -> Hand:
    """The hand loaded from Python with the default roles."""
    return Hand.from_urdf(SOFT_HAND, package_dirs=[HANDS])


# ---------------------------------------------------------------------- loading hands
@requires_hands()
def test_hand_file_gives_the_five_fingers(tmp_path):
    path = _write(tmp_path, "[hand]\n")
    hand = modelfile.load(path).hand()
    assert tuple(hand.fingers) == ("thumb", "index", "middle", "ring", "little")
    for name, f in hand.fingers.items():
        assert f.n == (2 if name == "thumb" else 3), name
    assert hand.locked["soft_hand_synergy_joint"] == 0.0
    # package_dirs relative to the file were resolved: the meshes are found
    assert hand.robot.package_dirs == (str(HANDS.resolve()),)


@requires_hands()
def test_hand_table_options_reach_the_hand(tmp_path):
    body = (
        "[hand]\n"
        'palm = "soft_hand_palm_link"\n'
        'inputs = ["soft_hand_index_abd_joint"]\n'
        "[locked]\n"
        "soft_hand_synergy_joint = 0.5\n"
    )
    hand = modelfile.load(_write(tmp_path, body)).hand()
    assert hand.palms == ("soft_hand_palm_link",)
    assert hand.inputs == {"soft_hand_index_abd_joint": 0.0}
    # soft_hand.urdf: the little finger's abduction mimics the synergy with 0.4 (README)
    assert hand.locked["soft_hand_little_abd_joint"] == pytest.approx(0.2)


@requires_hands()
def test_bundled_example_loads():
    mf = modelfile.load(ROOT / "tests" / "data" / "soft_hand.toml")
    hand = mf.hand()
    assert {k: f.n for k, f in hand.fingers.items()} == {
        "thumb": 2,
        "index": 3,
        "middle": 3,
        "ring": 3,
        "little": 3,
    }
    np.testing.assert_allclose(hand["index"].masses, [0.010, 0.010, 0.010])


# ---------------------------------------------------------------------- masses
@requires_hands()
def test_doubled_masses_double_gravity(tmp_path, reference):
    masses = _urdf_masses()
    body = "[hand]\n[masses]\n" + "".join(f"{k} = {2.0 * v!r}\n" for k, v in masses.items())
    hand = modelfile.load(_write(tmp_path, body)).hand()
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = np.concatenate(
            [
                f.lower + (f.upper - f.lower) * rng.uniform(0.1, 0.9, f.n)
                for f in hand.fingers.values()
            ]
        )
        G0, G1 = reference.gravity(q, G), hand.gravity(q, G)
        for k in hand.fingers:
            assert np.any(np.abs(G0[k]) > 1e-6), k  # gravity is not trivially zero here
            # twice every mass, centres of mass unchanged: twice every gravity torque
            np.testing.assert_allclose(G1[k], 2.0 * G0[k], rtol=1e-10, atol=1e-14)
    # the phalanx masses are the file's numbers
    want = [2.0 * masses[p] for p in hand["index"].phalanges]
    np.testing.assert_allclose(hand["index"].masses, want, rtol=1e-12)


@requires_hands()
def test_com_moves_the_gravity_torque_as_a_point_mass_would(tmp_path, reference):
    # Move the index distal phalanx's centre of mass by d (link frame): the gravity
    # torque on each joint j above it changes by -(omega_j x R d) . (m g), omega_j the
    # joint's unit axis in the base frame, R the link's orientation.
    link = "soft_hand_index_distal_link"
    ref_link = reference.robot.link(link)
    m = ref_link.inertial.mass
    c0 = np.asarray(ref_link.inertial.origin, float)[:3, 3]
    d = np.array([0.01, 0.004, -0.006])
    c1 = [float(x) for x in c0 + d]
    body = f"[hand]\n[masses]\n{link} = {m!r}\n[com]\n{link} = [{c1[0]!r}, {c1[1]!r}, {c1[2]!r}]\n"
    hand = modelfile.load(_write(tmp_path, body)).hand()
    q = np.full(reference.n, 0.4)
    dG = hand.gravity(q, G)["index"] - reference.gravity(q, G)["index"]
    import pinocchio as pin

    model = reference.model
    data = model.createData()
    qf = reference.full_configuration(q)
    pin.forwardKinematics(model, data, qf)
    pin.updateFramePlacements(model, data)
    R = data.oMf[model.getFrameId(link)].rotation
    f = reference["index"]
    S = f.S
    names = f.robot.movable_joints
    # dG_k = sum_j S[j, k] * (-(axis_j x R d) . m g)   (Pinocchio's sign: g = dV/dq)
    want = np.zeros(f.n)
    for j in f.joints:
        row = S[names.index(j)]
        jid = model.getJointId(j)
        axis = data.oMi[jid].rotation @ f.robot.joint(j).axis
        want -= row * np.dot(np.cross(axis, R @ d), m * np.asarray(G))
    assert np.linalg.norm(want) > 1e-5
    np.testing.assert_allclose(dG, want, rtol=1e-9, atol=1e-12)


@requires_hands()
def test_masses_from_file_equal_masses_from_python(tmp_path, reference):
    body = (
        "[hand]\n[masses]\nsoft_hand_index_distal_link = 0.02\n"
        "[inertia]\nsoft_hand_index_distal_link = [1e-6, 2e-6, 3e-6, 0.0, 0.0, 0.0]\n"
    )
    hand = modelfile.load(_write(tmp_path, body)).hand()
    py = reference.with_masses(
        {"soft_hand_index_distal_link": 0.02},
        inertia={"soft_hand_index_distal_link": (1e-6, 2e-6, 3e-6, 0.0, 0.0, 0.0)},
    )
    q = np.full(reference.n, 0.2)
    for k in reference.fingers:
        np.testing.assert_allclose(hand.gravity(q, G)[k], py.gravity(q, G)[k], atol=1e-15)


def test_masses_need_a_hand_table(tmp_path):
    text = FINGER_TOML.read_text() + "\n[masses]\nsofthand_finger_distal_link = 0.01\n"
    path = tmp_path / "finger.toml"
    path.write_text(
        text.replace(
            '"softhand_finger.urdf"', f'"{_rel(ROOT / "urdf" / "softhand_finger.urdf", tmp_path)}"'
        )
    )
    with pytest.raises(hm.ModelFileError, match=r"\[masses\] needs a \[hand\] table") as e:
        modelfile.load(path)
    assert str(path) in str(e.value)


def test_one_finger_file_as_a_one_finger_hand(tmp_path):
    urdf = ROOT / "urdf" / "softhand_finger.urdf"
    path = tmp_path / "finger_hand.toml"
    path.write_text(
        f'[model]\nurdf = "{_rel(urdf, tmp_path)}"\n[hand]\n[masses]\n'
        "softhand_finger_distal_link = 0.05\n"
    )
    hand = modelfile.load(path).hand()
    (finger,) = hand.fingers.values()
    plain = hm.Finger.from_urdf(urdf)
    i = list(plain.phalanges).index("softhand_finger_distal_link")
    want = plain.masses.copy()
    want[i] = 0.05
    np.testing.assert_allclose(finger.masses, want)


# ---------------------------------------------------------------------- roles
ROLES_TOML = """
[roles]
rigid_rules = []
synergy_patterns = ['.*synergy.*']
[roles.rigid]
soft_hand_index_outer_joint_mimic = ["soft_hand_index_outer_joint", 1.0, 0.0]
"""
ROLES_PY = CouplingRoles(
    rigid={"soft_hand_index_outer_joint_mimic": ("soft_hand_index_outer_joint", 1.0, 0.0)},
    rigid_rules=(),
    synergy_patterns=(".*synergy.*",),
)


@requires_hands()
def test_roles_from_file_equal_roles_from_python(tmp_path, reference):
    mf = modelfile.load(_write(tmp_path, "[hand]\n" + ROLES_TOML))
    assert mf.roles == ROLES_PY
    hand = mf.hand()
    py = Hand.from_urdf(SOFT_HAND, ROLES_PY, package_dirs=[HANDS])
    assert hand.coordinate_names == py.coordinate_names
    np.testing.assert_array_equal(hand.coupling.S, py.coupling.S)
    for k in py.fingers:
        np.testing.assert_array_equal(hand[k].S, py[k].S)
    # and they are not the defaults: with no name rules the rolling halves are free,
    # except the one tied explicitly
    assert hand["index"].n == 5 and hand["middle"].n == 6
    assert hand.n != reference.n


@requires_hands()
def test_coupling_table_adds_rigid_couplings_to_the_roles(tmp_path):
    body = (
        "[hand]\n[roles]\nrigid_rules = []\n[coupling]\n"
        'soft_hand_middle_inner_joint_mimic = ["soft_hand_middle_inner_joint", 1.0, 0.0]\n'
    )
    hand = modelfile.load(_write(tmp_path, body)).hand()
    assert hand["middle"].n == 5 and hand["index"].n == 6


def test_roles_apply_to_a_single_finger(tmp_path):
    # softhand_finger.urdf ties each *_mimic half with a <mimic>; roles without name
    # rules but with that tie given explicitly for the distal joint only
    text = FINGER_TOML.read_text()
    doc = toml_loads(text, str(FINGER_TOML))
    plain = modelfile.load(FINGER_TOML).finger()
    urdf_rel = _rel(ROOT / "urdf" / doc["model"]["urdf"], tmp_path)
    path = tmp_path / "roles_finger.toml"
    path.write_text(
        text.replace(f'"{doc["model"]["urdf"]}"', f'"{urdf_rel}"')
        + "\n[roles]\nuse_mimic = false\nrigid_rules = []\n"
    )
    free = modelfile.load(path).finger()
    # every <mimic> ignored, no name rule: both halves of each rolling joint are free
    n_joints = len(plain.joints)
    assert plain.n == 3 and free.n == n_joints and n_joints > plain.n
    # default roles reproduce the file's own reading
    path.write_text(text.replace(f'"{doc["model"]["urdf"]}"', f'"{urdf_rel}"') + "\n[roles]\n")
    same = modelfile.load(path).finger()
    np.testing.assert_array_equal(same.S, plain.S)


# ---------------------------------------------------------------------- round trip
@requires_hands()
def test_save_load_round_trip(tmp_path):
    body = (
        "[hand]\n"
        'palm = "soft_hand_palm_link"\n'
        "tips = [0.02, 0.0, 0.0]\n"
        "[hand.inputs]\nsoft_hand_index_abd_joint = 0.1\n"
        "[hand.phalanges]\n"
        'index = ["soft_hand_index_proximal_link", "soft_hand_index_middle_link", '
        '"soft_hand_index_distal_link"]\n'
        "[locked]\nsoft_hand_synergy_joint = 0.25\n"
        + ROLES_TOML
        + "[masses]\nsoft_hand_index_distal_link = 0.02\nsoft_hand_thumb_distal_link = 0.03\n"
        "[com]\nsoft_hand_index_distal_link = [0.01, 0.0, 0.002]\n"
        "[inertia]\nsoft_hand_thumb_distal_link = [1e-6, 2e-6, 3e-6, 0.0, 0.0, 0.0]\n"
    )
    mf = modelfile.load(_write(tmp_path, body))
    out = mf.save(tmp_path / "elsewhere" / "copy.toml")
    back = modelfile.load(out)
    for name in ("urdf", "package_dirs", "roles", "masses", "com", "inertia", "locked"):
        assert getattr(back, name) == getattr(mf, name), name
    for name in ("palm", "inputs", "tips", "phalanges"):
        assert getattr(back.hand_table, name) == getattr(mf.hand_table, name), name
    assert back.hand_table.tips == (0.02, 0.0, 0.0)
    assert back.hand_table.inputs == {"soft_hand_index_abd_joint": 0.1}
    a, b = mf.hand(), back.hand()
    q = np.full(a.n, 0.3)
    for k in a.fingers:
        np.testing.assert_array_equal(a[k].S, b[k].S)
        np.testing.assert_allclose(a.gravity(q, G)[k], b.gravity(q, G)[k], rtol=0, atol=0)


def test_round_trip_per_finger_tips_and_defaults(tmp_path):
    mf = modelfile.ModelFile(
        path=None,
        urdf=ROOT / "urdf" / "softhand_gripper.urdf",
        hand_table={"tips": {"a": "some_link", "b": [0.01, 0.0, 0.0]}},
        roles=CouplingRoles().to_mapping(),
    )
    back = modelfile.load(mf.save(tmp_path / "g.toml"))
    assert back.hand_table.tips == {"a": "some_link", "b": (0.01, 0.0, 0.0)}
    assert back.roles == CouplingRoles()


def test_single_finger_format_unchanged(tmp_path):
    mf = modelfile.load(FINGER_TOML)
    assert mf.hand_table is None and mf.roles is None and not mf.masses
    doc = mf.to_dict()
    assert set(doc) <= {
        "model",
        "transmission",
        "motor",
        "elastic",
        "contacts",
        "coupling",
        "locked",
    }
    back = modelfile.load(mf.save(tmp_path / "f.toml"))
    np.testing.assert_array_equal(back.finger().S, mf.finger().S)
    with pytest.raises(hm.ModelFileError, match=r"no \[hand\] table"):
        mf.hand()


# ---------------------------------------------------------------------- info
@requires_hands()
def test_info_lists_the_hand_fingers(tmp_path, capsys):
    path = _write(tmp_path, "[hand]\n[masses]\nsoft_hand_index_distal_link = 0.02\n")

    class Args:
        pass

    args = Args()
    args.path = str(path)
    args.package_dir = []
    assert _cli.run(args) == 0
    out = capsys.readouterr().out
    assert "a hand with 5 finger(s)" in out
    for name in ("thumb", "index", "middle", "ring", "little"):
        assert f"finger {name!r}" in out
    assert "masses replaced" in out


# ---------------------------------------------------------------------- bad tables
BAD_AT_LOAD = [
    ("[hand]\nfoo = 1\n", "foo"),
    ("[hand]\npackage_dirs = []\n", "package_dirs"),
    ("[hand]\npalm = 3\n", "palm"),
    ("[hand]\ninputs = [1]\n", "inputs"),
    ('[hand]\ninputs = "j"\n', "inputs"),
    (
        '[hand.inputs]\nsoft_hand_index_abd_joint = "x"\n',
        r"\[hand.inputs\] soft_hand_index_abd_joint",
    ),
    ("[hand]\ntips = [0.1, 0.2]\n", "tips"),
    ("[hand.tips]\nindex = [0.1]\n", r"\[hand.tips\] index"),
    ('[hand.phalanges]\nindex = "soft_hand_index_distal_link"\n', r"\[hand.phalanges\] index"),
    ("[hand]\n[roles]\nrigidd = {}\n", "rigidd"),
    ('[hand]\n[roles]\nsynergy_patterns = "synergy"\n', "synergy_patterns"),
    ("[hand]\n[roles]\nuse_mimic = 1\n", "use_mimic"),
    ("[hand]\n[roles]\nsynergy_patterns = ['(']\n", "synergy pattern"),
    (
        "[hand]\n[masses]\nsoft_hand_index_distal_link = -1.0\n",
        r"\[masses\] soft_hand_index_distal_link",
    ),
    (
        '[hand]\n[masses]\nsoft_hand_index_distal_link = "heavy"\n',
        r"\[masses\] soft_hand_index_distal_link",
    ),
    (
        "[hand]\n[masses]\nsoft_hand_index_distal_link = true\n",
        r"\[masses\] soft_hand_index_distal_link",
    ),
    ("[hand]\nmasses = 2\n", "masses"),
    (
        "[hand]\n[masses]\nsoft_hand_index_distal_link = 0.1\n"
        "[com]\nsoft_hand_index_distal_link = [1, 2]\n",
        r"\[com\] soft_hand_index_distal_link",
    ),
    (
        "[hand]\n[com]\nsoft_hand_index_distal_link = [0, 0, 0]\n",
        r"\[com\] soft_hand_index_distal_link has no mass",
    ),
    (
        "[hand]\n[masses]\nsoft_hand_index_distal_link = 0.1\n"
        "[inertia]\nsoft_hand_index_distal_link = [1, 2, 3]\n",
        r"\[inertia\] soft_hand_index_distal_link",
    ),
    ("[hand]\n[masses]\nsoft_hand_index_distal_link = 0.1\n", None),  # sanity: valid
]


@requires_hands()
@pytest.mark.parametrize("body, match", BAD_AT_LOAD)
def test_bad_tables_at_load(tmp_path, body, match):
    path = _write(tmp_path, body)
    if match is None:
        modelfile.load(path)
        return
    with pytest.raises(hm.ModelFileError, match=match) as e:
        modelfile.load(path)
    assert str(path) in str(e.value)


def test_roles_and_hand_must_be_tables():
    urdf = ROOT / "urdf" / "softhand_gripper.urdf"
    with pytest.raises(hm.ModelFileError, match=r"\[roles\] must be a table"):
        modelfile.ModelFile(path=None, urdf=urdf, roles=3)
    with pytest.raises(hm.ModelFileError, match=r"\[hand\] must be a table"):
        modelfile.ModelFile(path=None, urdf=urdf, hand_table=["palm"])
    with pytest.raises(hm.ModelFileError, match=r"\[hand\] must be a table"):
        modelfile.loads(f'hand = 1\n[model]\nurdf = "{urdf}"\n')


def test_bad_model_keys_with_a_hand(tmp_path):
    urdf = _rel(ROOT / "urdf" / "softhand_gripper.urdf", tmp_path)
    cases = [
        ('tip = "x"', "tip"),
        ('phalanges = ["x"]', "phalanges"),
        ('ignore_mimic = ["x"]', "ignore_mimic"),
    ]
    for line, key in cases:
        path = tmp_path / "bad.toml"
        path.write_text(f'[model]\nurdf = "{urdf}"\n{line}\n[hand]\n')
        with pytest.raises(hm.ModelFileError, match=rf"\[model\] {key}") as e:
            modelfile.load(path)
        assert str(path) in str(e.value)
    path.write_text(f'[model]\nurdf = "{urdf}"\nignore_mimic = ["x"]\n[roles]\n')
    with pytest.raises(hm.ModelFileError, match=r"ignore_mimic and \[roles\]"):
        modelfile.load(path)


BAD_AT_BUILD = [
    ('[hand]\npalm = "no_such_link"\n', "no_such_link"),
    ("[hand]\n[locked]\nno_such_joint = 0.1\n", "no_such_joint"),
    ('[hand]\ninputs = ["no_such_joint"]\n', "no_such_joint"),
    ("[hand.tips]\npinky = [0.02, 0.0, 0.0]\n", "pinky"),
    (
        '[hand]\n[roles.rigid]\nno_such_joint = ["soft_hand_index_outer_joint", 1.0]\n',
        "no_such_joint",
    ),
    ("[hand]\n[masses]\nno_such_link = 0.1\n", r"\[masses\].*no_such_link"),
    (
        "[hand]\n[contacts.no_such_link]\npoint = [0, 0, 0]\ndirection = [0, 0, 1]\n",
        r"\[contacts.no_such_link\]",
    ),
    (
        "[hand]\n[contacts.soft_hand_index_distal_link]\n"
        "point = [0, 0, 0]\ndirection = [0, 0, 0]\n",
        r"\[contacts\]",
    ),
    (
        "[hand]\n[roles.rigid]\n"
        'soft_hand_index_outer_joint_mimic = "soft_hand_index_outer_joint"\n'
        '[coupling]\nsoft_hand_index_outer_joint_mimic = ["soft_hand_index_outer_joint", 1.0]\n',
        r"\[coupling\] and in \[roles\]",
    ),
]


@requires_hands()
@pytest.mark.parametrize("body, match", BAD_AT_BUILD)
def test_bad_tables_at_build(tmp_path, body, match):
    path = _write(tmp_path, body)
    mf = modelfile.load(path)
    with pytest.raises(hm.ModelFileError, match=match) as e:
        mf.hand()
    assert str(path) in str(e.value)


@requires_hands()
def test_contacts_go_to_the_finger_of_their_link(tmp_path):
    body = (
        "[hand]\n[contacts.soft_hand_index_distal_link]\n"
        "point = [0.01, 0.0, 0.001]\ndirection = [0.0, 0.0, 1.0]\n"
    )
    hand = modelfile.load(_write(tmp_path, body)).hand()
    ref = Hand.from_urdf(SOFT_HAND, package_dirs=[HANDS])
    np.testing.assert_allclose(hand["index"].contacts[-1].point, [0.01, 0.0, 0.001])
    # the other phalanges keep their default contacts
    np.testing.assert_allclose(hand["index"].contacts[0].point, ref["index"].contacts[0].point)
    np.testing.assert_allclose(hand["middle"].contacts[-1].point, ref["middle"].contacts[-1].point)
    assert not np.allclose(ref["index"].contacts[-1].point, [0.01, 0.0, 0.001])


def test_finger_on_a_hand_file_says_use_hand(tmp_path):
    urdf = _rel(ROOT / "urdf" / "softhand_gripper.urdf", tmp_path)
    path = tmp_path / "g.toml"
    path.write_text(f'[model]\nurdf = "{urdf}"\n[hand]\n')
    mf = modelfile.load(path)
    with pytest.raises(hm.ModelFileError, match=r"ModelFile.hand\(\)"):
        mf.finger()
    assert len(mf.hand().fingers) == 2


# ---------------------------------------------------------------------- built once
def test_hand_is_built_once_with_contacts_and_masses(tmp_path, monkeypatch):
    urdf = _rel(ROOT / "urdf" / "softhand_gripper.urdf", tmp_path)
    path = tmp_path / "g.toml"
    path.write_text(
        f'[model]\nurdf = "{urdf}"\n[hand]\n'
        "[contacts.right_distal_link]\npoint = [0.004, 0.0, 0.001]\ndirection = [0.0, 0.0, 1.0]\n"
        "[masses]\nleft_distal_link = 0.02\n"
    )
    mf = modelfile.load(path)
    builds, inits = [], []
    real_build, real_init = Hand.build.__func__, Hand.__init__

    def counting_build(cls, robot, spec):
        builds.append(spec)
        return real_build(cls, robot, spec)

    def counting_init(self, *args, **kwargs):
        inits.append(1)
        real_init(self, *args, **kwargs)

    monkeypatch.setattr(Hand, "build", classmethod(counting_build))
    monkeypatch.setattr(Hand, "__init__", counting_init)
    hand = mf.hand()
    assert len(builds) == 1 and len(inits) == 1
    # the contact went to the finger of its link, the mass to its link
    assert builds[0].contacts == {
        "right": {"right_distal_link": ((0.004, 0.0, 0.001), (0.0, 0.0, 1.0))}
    }
    np.testing.assert_allclose(hand["right"].contacts[-1].point, [0.004, 0.0, 0.001])
    assert hand["left"].masses[-1] == pytest.approx(0.02)
    # the fingers keep the names the hand gave them
    assert [f.name for f in hand.fingers.values()] == ["left", "right"]


def test_finger_takes_the_file_name_when_built(tmp_path):
    finger = modelfile.load(FINGER_TOML).finger()
    assert finger.name == modelfile.load(FINGER_TOML).name


# ---------------------------------------------------------------------- TOML itself
def test_toml_write_read_round_trip(tmp_path):
    from handmodel.modelfile.toml import read_toml, toml_dumps, write_toml

    doc = {
        "model": {"urdf": "a b/finger.urdf", "gravity": np.array([0.0, 0.0, -9.81])},
        "hand": {},
        "calibration": {
            "samples": np.int64(12),
            "cost": np.float64(1.5e-7),
            "at_bound": [np.bool_(True), False],
            "rms": (0.1, 0.2),
            "units": 'k [N/m], "quoted", back\\slash\nnew line',
        },
        "contacts": {"a link": {"point": [0.0, 1e-3, 2.0], "direction": [0, 0, 1]}},
        "roles": {"rigid_rules": [["(.+)_mimic", "\\1"]], "use_mimic": True},
    }
    text = toml_dumps(doc, "first line\nsecond line")
    assert text.startswith("# first line\n# second line\n")
    back = toml_loads(text, "<test>")
    assert back == {
        "model": {"urdf": "a b/finger.urdf", "gravity": [0.0, 0.0, -9.81]},
        "hand": {},
        "calibration": {
            "samples": 12,
            "cost": 1.5e-7,
            "at_bound": [True, False],
            "rms": [0.1, 0.2],
            "units": 'k [N/m], "quoted", back\\slash\nnew line',
        },
        "contacts": {"a link": {"point": [0.0, 1e-3, 2.0], "direction": [0, 0, 1]}},
        "roles": {"rigid_rules": [["(.+)_mimic", "\\1"]], "use_mimic": True},
    }
    out = write_toml(tmp_path / "sub" / "doc.toml", doc, "header")
    assert read_toml(out) == back
    with pytest.raises(hm.ModelFileError, match="cannot write"):
        toml_dumps({"t": {"x": object()}})


def test_hand_file_round_trips_through_the_writer(tmp_path):
    urdf = ROOT / "urdf" / "softhand_gripper.urdf"
    mf = modelfile.ModelFile(
        path=None,
        urdf=urdf,
        hand_table={"palm": "gripper_base", "inputs": {"j": 0.25}},
        locked={"k": 0.5},
        masses={"left_distal_link": 0.02},
        com={"left_distal_link": (0.01, 0.0, 0.0)},
    )
    back = modelfile.load(mf.save(tmp_path / "h.toml"))
    for name in ("urdf", "locked", "masses", "com", "gravity", "roles"):
        assert getattr(back, name) == getattr(mf, name), name
    for name in ("palm", "inputs", "tips", "phalanges"):
        assert getattr(back.hand_table, name) == getattr(mf.hand_table, name), name
    assert back.to_dict() == dataclasses.replace(mf, path=back.path).to_dict()
