"""The kinematics backend seam: both backends agree, and a finger chooses and reports one."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from test_planar_batch import _random_chain_urdf

import handmodel as hm
from handmodel.designs import softhand
from handmodel.model.backends import (
    BACKENDS,
    ContactProblem,
    KinematicsBackend,
    PinocchioBackend,
    PlanarChain,
    compile_planar,
)
from handmodel.model.backends import planar as _planar

ROOT = Path(__file__).resolve().parent.parent
TOL = 1e-12


def _shipped() -> list[tuple[str, hm.Finger]]:
    """Every bundled URDF that loads as a single finger."""
    out = []
    for path in sorted((ROOT / "urdf").glob("*.urdf")):
        try:
            out.append((path.name, hm.Finger.from_urdf(path)))
        except hm.FingerError:  # a hand or gripper: several fingers
            continue
    return out


def _random(seed: int, phalanges: int = 3) -> hm.Finger:
    rng = np.random.default_rng(seed)
    robot = hm.description.load(_random_chain_urdf(rng, phalanges), from_string=True)
    contacts = {
        f"phalanx{i}": (rng.uniform(-0.01, 0.02, 3), rng.normal(size=3)) for i in range(phalanges)
    }
    return hm.Finger.from_description(robot, contacts)


FINGERS = [*_shipped(), ("random chain 3", _random(11)), ("random chain 4", _random(12, 4))]
IDS = [name for name, _ in FINGERS]


def _postures(finger: hm.Finger, rng, count: int = 30) -> np.ndarray:
    lo = np.where(np.isfinite(finger.lower), finger.lower, -1.5)
    hi = np.where(np.isfinite(finger.upper), finger.upper, 1.5)
    return rng.uniform(lo - 0.3, hi + 0.3, size=(count, finger.n))


def _close(a, b, scale: float = 1.0) -> None:
    assert (a is None) == (b is None)
    if a is not None:
        assert np.shape(a) == np.shape(b)
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL * scale)


def test_shipped_designs_are_found():
    names = [name for name, _ in _shipped()]
    assert "softhand_finger.urdf" in names


# ---------------------------------------------------------------------- agreement
@pytest.mark.parametrize(("name", "finger"), FINGERS, ids=IDS)
def test_both_backends_agree(name, finger, rng):
    planar, reference = finger.backend, finger.reference
    assert isinstance(planar, PlanarChain), finger.planar_reason
    assert isinstance(reference, PinocchioBackend)
    q = _postures(finger, rng)
    points, dirs = finger.contact_points_local, finger.contact_directions_local
    for a, b in zip(planar.kinematics(q), reference.kinematics(q)):
        _close(a, b)
    for a, b in zip(
        planar.contact_frames(q, points, dirs), reference.contact_frames(q, points, dirs)
    ):
        _close(a, b)
    scale = max(1.0, float(np.abs(reference.gravity(q, np.array([0, 0, -9.81]))).max()))
    for g in (None, np.array([0.3, -1.0, -9.81]), rng.normal(size=(len(q), 3)) * 9.81):
        for frames in (True, False):
            got = planar.contact_problem(q, points, dirs, g, frames=frames)
            ref = reference.contact_problem(q, points, dirs, g, frames=frames)
            assert isinstance(got, ContactProblem) and got.frames == frames
            _close(got.A, ref.A)
            _close(got.points, ref.points)
            _close(got.directions, ref.directions)
            _close(got.gravity, ref.gravity, scale)
        if g is not None:
            _close(planar.gravity(q, g), reference.gravity(q, g), scale)


@pytest.mark.parametrize(("name", "finger"), FINGERS, ids=IDS)
def test_finger_contact_problem_is_the_backends(name, finger, rng):
    q = _postures(finger, rng, 12)
    g = np.array([0.0, -1.0, -9.81])
    auto = finger.contact_problem(q, g)
    pin = finger.contact_problem(q, g, backend="pinocchio")
    for fld in dataclasses.fields(ContactProblem):
        _close(getattr(auto, fld.name), getattr(pin, fld.name), 10.0)
    _close(auto.A, finger.reduced_jacobian(q))
    _close(auto.gravity, finger.gravity(q, g))
    _close(auto.points, finger.contact_points(q))
    one = finger.contact_problem(q[0])  # always batched, no gravity
    assert one.A.shape == (1, finger.n, finger.m) and one.gravity is None


def test_contact_problem_rejects_bad_input():
    finger = softhand.finger()
    with pytest.raises(hm.InputError, match="q must have shape"):
        finger.contact_problem([0.1, 0.2])
    with pytest.raises(hm.InputError, match="g must have shape"):
        finger.contact_problem([0.1, 0.2, 0.3], g=[0.0, -9.81])
    with pytest.raises(hm.InputError, match="gravity must have shape"):
        ContactProblem(np.zeros((2, 3, 3)), gravity=np.zeros((2, 2)))
    with pytest.raises(hm.InputError, match="A must have shape"):
        ContactProblem(np.zeros((3, 3)))


def test_the_protocol_is_met_by_both_backends():
    finger = softhand.finger()
    for backend in (finger.backend, finger.reference):
        assert isinstance(backend, KinematicsBackend)
        assert (backend.n, backend.m) == (finger.n, finger.m)
        assert backend.name in BACKENDS
        assert backend.gravity_ok and backend.gravity_reason == ""


# ---------------------------------------------------------------------- choice
def test_bundled_finger_uses_the_planar_chain():
    finger = hm.Finger.from_urdf(ROOT / "urdf" / "softhand_finger.urdf")
    assert isinstance(finger.backend, PlanarChain)
    assert finger.backend.name == "planar" and finger.planar_reason == ""
    assert finger.reference.name == "pinocchio"


def _tilted() -> hm.Finger:
    """Axes 1e-8 rad off parallel, written to 5 digits (more than their rounding):
    planar enough for the finger, not for the compiler."""
    text = softhand.finger_urdf(3).replace(
        '<axis xyz="0 -1 0"/>', '<axis xyz="1.0000e-8 -1 0"/>', 3
    )
    return hm.Finger.from_description(hm.description.load(text, from_string=True))


def test_uncompilable_finger_reports_why(rng):
    finger = _tilted()
    assert finger.backend is finger.reference
    assert "not parallel to the flexion axis" in finger.planar_reason
    q = rng.uniform(0, 0.7, size=(3, 3))
    with pytest.raises(hm.FingerError, match="not parallel"):
        finger.contact_problem(q, backend="planar")
    points, dirs = finger.contact_points_local, finger.contact_directions_local
    ref = finger.reference.contact_problem(q, points, dirs)
    np.testing.assert_array_equal(finger.contact_problem(q).A, ref.A)
    robot = finger.robot
    with pytest.raises(hm.FingerError, match="cannot be compiled to a planar chain"):
        hm.Finger.from_description(robot, backend="planar")


def test_backend_chosen_at_build():
    robot = hm.description.load(softhand.finger_urdf(3), from_string=True)
    slow = hm.Finger.from_description(robot, backend="pinocchio")
    assert slow.backend is slow.reference
    assert "backend='pinocchio'" in slow.planar_reason
    with pytest.raises(hm.FingerError, match="no compiled planar model"):
        slow.kinematics([0.1, 0.2, 0.3], backend="planar")
    assert isinstance(hm.Finger.from_description(robot, backend="planar").backend, PlanarChain)
    with pytest.raises(hm.ParameterError, match="unknown backend"):
        hm.Finger.from_description(robot, backend="fast")
    with pytest.raises(hm.ParameterError, match="unknown backend"):
        slow.contact_problem([0.1, 0.2, 0.3], backend="fast")


def test_planar_chain_compiles_from_a_pinocchio_backend(rng):
    """No finger needed: a description, a coupling and the phalanges."""
    finger = softhand.finger()
    reference = PinocchioBackend(finger.robot, finger.coupling, finger.phalanx_info)
    chain, reason = compile_planar(reference, finger.flexion_axis)
    assert reason == "" and isinstance(chain, PlanarChain)
    q = rng.uniform(0, 0.7, size=(5, 3))
    for a, b in zip(chain.kinematics(q), finger.kinematics(q, backend="pinocchio")):
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL)


def test_gravity_falls_back_when_only_it_is_refused(monkeypatch, rng):
    real = _planar.PlanarChain.gravity
    monkeypatch.setattr(_planar.PlanarChain, "gravity", lambda self, q, g: real(self, q, g) + 1)
    finger = softhand.finger()
    monkeypatch.undo()
    assert isinstance(finger.backend, PlanarChain) and not finger.backend.gravity_ok
    assert "gravity differs" in finger.backend.gravity_reason
    q = rng.uniform(0, 0.7, size=(4, 3))
    g = np.array([0.0, 0.0, -9.81])
    problem = finger.contact_problem(q, g)
    np.testing.assert_array_equal(problem.gravity, finger.reference.gravity(q, g))
    with pytest.raises(hm.FingerError, match="gravity differs"):
        finger.contact_problem(q, g, backend="planar")
    with pytest.raises(hm.FingerError, match="gravity is not compiled"):
        finger.backend.gravity(q, g)


# ---------------------------------------------------------------------- arrays
def test_phalanx_and_contact_arrays():
    finger = softhand.finger()
    info = finger.phalanx_info
    np.testing.assert_array_equal(finger.phalanx_directions, [p.direction for p in info])
    np.testing.assert_array_equal(finger.phalanx_starts, [p.start for p in info])
    np.testing.assert_array_equal(finger.phalanx_ends, [p.end for p in info])
    np.testing.assert_array_equal(finger.phalanx_lengths, [p.length for p in info])
    assert finger.phalanx_directions.shape == (finger.m, 3)
    assert finger.phalanx_lengths.shape == (finger.m,)
    np.testing.assert_array_equal(finger.contact_points_local, [c.point for c in finger.contacts])
    np.testing.assert_array_equal(
        finger.contact_directions_local, [c.direction for c in finger.contacts]
    )
    with pytest.raises(ValueError):
        finger.contact_points_local[0, 0] = 1.0
