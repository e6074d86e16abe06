"""xacro files: macros, arguments, includes and ``$(find pkg)`` through package_dirs.

The expanded finger is compared with the same finger written out as plain URDF by the
test: same joints, same phalanx lengths, same reduced Jacobian.
"""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.exceptions import URDFError

pytest.importorskip("xacrodoc", reason="needs the xacro extra (pip install 'handmodel[xacro]')")

MACROS = """<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
<xacro:macro name="phalanx" params="i parent x length">
  <link name="p${i}"><visual><origin xyz="${length / 2} 0 0"/>
    <geometry><box size="${length} 0.01 0.01"/></geometry></visual></link>
  <joint name="j${i}" type="revolute"><parent link="${parent}"/><child link="p${i}"/>
    <origin xyz="${x} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
</xacro:macro>
</robot>
"""

TOP = """<robot name="finger" xmlns:xacro="http://www.ros.org/wiki/xacro">
<xacro:arg name="distal" default="0.02"/>
<xacro:arg name="three" default="true"/>
<xacro:property name="distal" value="$(arg distal)"/>
<xacro:include filename="$(find fingerpkg)/urdf/macros.xacro"/>
<link name="base"/>
<xacro:phalanx i="0" parent="base" x="0" length="0.04"/>
<xacro:if value="$(arg three)">
  <xacro:phalanx i="1" parent="p0" x="0.04" length="0.03"/>
  <xacro:phalanx i="2" parent="p1" x="0.03" length="${distal}"/>
  <link name="tip"/><joint name="tip_joint" type="fixed"><parent link="p2"/>
    <child link="tip"/><origin xyz="${distal} 0 0"/></joint>
</xacro:if>
</robot>
"""


def _plain(distal: float) -> str:
    parts, parent, x = ['<robot name="finger"><link name="base"/>'], "base", 0.0
    for i, L in enumerate((0.04, 0.03, distal)):
        parts.append(
            f'<link name="p{i}"><visual><origin xyz="{L / 2} 0 0"/><geometry>'
            f'<box size="{L} 0.01 0.01"/></geometry></visual></link>'
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="p{i}"/><origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>'
        )
        parent, x = f"p{i}", L
    parts.append(
        f'<link name="tip"/><joint name="tip_joint" type="fixed"><parent link="p2"/>'
        f'<child link="tip"/><origin xyz="{distal} 0 0"/></joint></robot>'
    )
    return "".join(parts)


@pytest.fixture
def xacro_file(tmp_path):
    pkg = tmp_path / "pkgs" / "fingerpkg" / "urdf"
    pkg.mkdir(parents=True)
    (pkg / "macros.xacro").write_text(MACROS)
    path = tmp_path / "finger.urdf.xacro"
    path.write_text(TOP)
    return path, str(tmp_path / "pkgs")


def test_a_xacro_finger_with_arguments_equals_its_plain_urdf(xacro_file, tmp_path):
    path, pkgs = xacro_file
    finger = hm.Finger.from_urdf(path, package_dirs=[pkgs], xacro_args={"distal": 0.025})
    (tmp_path / "plain.urdf").write_text(_plain(0.025))
    plain = hm.Finger.from_urdf(tmp_path / "plain.urdf")
    assert finger.joints == ("j0", "j1", "j2")
    np.testing.assert_allclose(finger.phalanx_lengths, [0.04, 0.03, 0.025], atol=1e-15)
    q = np.array([0.3, 0.5, 0.2])
    np.testing.assert_allclose(finger.reduced_jacobian(q), plain.reduced_jacobian(q), atol=1e-15)
    default = hm.Finger.from_urdf(path, package_dirs=[pkgs])
    np.testing.assert_allclose(default.phalanx_lengths[-1], 0.02, atol=1e-15)


def test_a_xacro_hand_and_a_model_file(xacro_file):
    from handmodel import modelfile

    path, pkgs = xacro_file
    hand = hm.Hand.from_urdf(path, package_dirs=[pkgs], xacro_args={"distal": 0.03})
    assert hand.fingers["finger0"].n == 3
    toml = path.parent / "finger.toml"
    toml.write_text(
        '[model]\nurdf = "finger.urdf.xacro"\npackage_dirs = ["pkgs"]\n'
        "[model.xacro_args]\ndistal = 0.035\n"
    )
    finger = modelfile.load(toml).finger()
    np.testing.assert_allclose(finger.phalanx_lengths[-1], 0.035, atol=1e-15)


def test_xacro_errors_name_the_problem(xacro_file, tmp_path):
    path, pkgs = xacro_file
    with pytest.raises(URDFError, match="cannot find package fingerpkg.*package_dirs"):
        hm.Finger.from_urdf(path, package_dirs=[str(tmp_path / "elsewhere")])
    with pytest.raises(URDFError, match="argument 'distl' is not declared.*'distal'"):
        hm.Finger.from_urdf(path, package_dirs=[pkgs], xacro_args={"distl": 0.03})
    (tmp_path / "plain.urdf").write_text(_plain(0.02))
    with pytest.raises(URDFError, match="not a .xacro file"):
        hm.Finger.from_urdf(tmp_path / "plain.urdf", xacro_args={"distal": 0.03})
