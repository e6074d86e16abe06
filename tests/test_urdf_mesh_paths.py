"""Mesh paths stay inside the URDF's folder, its package dirs and the folders allowed."""

from __future__ import annotations

import os

import numpy as np
import pytest

import handmodel as hm
from handmodel.description import geometry
from handmodel.description import urdf as _urdf

# one triangle; the secret has another, so a test can tell which file was read
_STL = (
    "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex {s} 0 0\n"
    "vertex 0 {s} 0\nendloop\nendfacet\nendsolid t\n"
)


def _urdf_text(filename: str) -> str:
    return (
        '<robot name="r"><link name="base"/>'
        f'<link name="l1"><visual><geometry><mesh filename="{filename}"/></geometry>'
        "</visual></link>"
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        "</robot>"
    )


@pytest.fixture
def tree(tmp_path):
    """Packages in tmp/ws: ws/pkg/urdf/r.urdf, ws/pkg/meshes/a.stl (side 1); outside
    them tmp/secret/evil.stl (side 7). Returns tmp/ws."""
    ws = tmp_path / "ws"
    (ws / "pkg" / "urdf").mkdir(parents=True)
    (ws / "pkg" / "meshes").mkdir()
    (tmp_path / "secret").mkdir()
    (ws / "pkg" / "meshes" / "a.stl").write_text(_STL.format(s=1))
    (tmp_path / "secret" / "evil.stl").write_text(_STL.format(s=7))
    return ws


def _robot(tree, filename: str, **kw):
    path = tree / "pkg" / "urdf" / "r.urdf"
    path.write_text(_urdf_text(filename))
    return _urdf.load(path, **kw)


def _vertices(robot) -> np.ndarray:
    (shape,) = geometry.shapes(robot, "l1")
    return geometry.load_mesh(robot, shape)[0]


def test_package_path_inside_the_package_dir_is_read(tree):
    robot = _robot(tree, "package://pkg/meshes/a.stl", package_dirs=[tree])
    assert np.max(_vertices(robot)) == 1.0  # the package's own mesh


@pytest.mark.parametrize(
    "filename",
    [
        "package://pkg/../../secret/evil.stl",
        "package://pkg/meshes/../../../secret/evil.stl",
        "package://../secret/evil.stl",
        "{secret}",  # absolute
        "file://{secret}",
        "../../../secret/evil.stl",  # relative, out of the URDF's folder
    ],
)
def test_paths_leaving_the_trusted_folders_are_refused(tree, filename):
    secret = tree.parent / "secret" / "evil.stl"
    robot = _robot(tree, filename.format(secret=secret), package_dirs=[tree])
    (shape,) = geometry.shapes(robot, "l1")
    with pytest.raises(hm.MeshPathError, match=r"link 'l1'.*outside.*allow_paths") as info:
        geometry.load_mesh(robot, shape)
    assert isinstance(info.value, hm.URDFError)
    assert str(secret) in str(info.value)  # names where it led
    assert info.value.link == "l1"
    # the phalanx measurement refuses it too (it does not silently skip it)
    with pytest.raises(hm.MeshPathError):
        geometry.geometry_points(robot, "l1")


def test_allow_paths_opts_in_to_another_folder(tree):
    secret = tree.parent / "secret" / "evil.stl"
    robot = _robot(tree, str(secret), allow_paths=[secret.parent])
    assert np.max(_vertices(robot)) == 7.0
    trusting = _robot(tree, f"file://{secret}", allow_paths=["/"])
    assert np.max(_vertices(trusting)) == 7.0


def test_a_symbolic_link_out_of_the_folder_is_refused(tree):
    link = tree / "pkg" / "urdf" / "inside.stl"
    os.symlink(tree.parent / "secret" / "evil.stl", link)
    robot = _robot(tree, "inside.stl")
    with pytest.raises(hm.MeshPathError, match="outside"):
        _vertices(robot)


def test_package_path_without_package_dir_resolves_against_the_urdf_folder(tree, monkeypatch):
    (tree / "pkg" / "urdf" / "pkg" / "meshes").mkdir(parents=True)
    (tree / "pkg" / "urdf" / "pkg" / "meshes" / "a.stl").write_text(_STL.format(s=3))
    elsewhere = tree.parent / "cwd"
    (elsewhere / "pkg" / "meshes").mkdir(parents=True)
    (elsewhere / "pkg" / "meshes" / "a.stl").write_text(_STL.format(s=5))
    monkeypatch.chdir(elsewhere)  # the old resolver read this one
    robot = _robot(tree, "package://pkg/meshes/a.stl")
    assert np.max(_vertices(robot)) == 3.0


def test_viewer_refuses_to_embed_a_file_outside(tree):
    path = tree / "pkg" / "urdf" / "f.urdf"
    text = _urdf_text(str(tree.parent / "secret" / "evil.stl"))
    text = text.replace(  # a second phalanx so that the chain is a finger
        "</robot>",
        '<link name="l2"><visual><geometry><box size="0.01 0.01 0.03"/></geometry></visual>'
        '</link><joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>'
        '<origin xyz="0 0.03 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
    )
    path.write_text(text)
    from handmodel.viz import ForceViewer

    allowed = hm.Finger.from_urdf(path, allow_paths=[tree.parent / "secret"])
    with ForceViewer(allowed, serve=False):  # positive control: allowed, it is drawn
        pass
    finger = hm.Finger.from_urdf(path)
    with pytest.raises(hm.ViewerError, match=r"link 'l1'.*evil\.stl.*outside") as info:
        ForceViewer(finger, serve=False)
    assert isinstance(info.value.__cause__, hm.MeshPathError)


def test_a_string_urdf_has_no_folder_for_relative_meshes():
    robot = _urdf.load(_urdf_text("meshes/a.stl"), from_string=True)
    (shape,) = geometry.shapes(robot, "l1")
    with pytest.raises(hm.URDFError, match="relative path.*string"):
        geometry.load_mesh(robot, shape)
