"""The compiled planar batch path against the per-sample Pinocchio loop, independent
derivations (finite differences, potential energy), the batched small-matrix functions,
the streaming estimator, and chunking."""

from __future__ import annotations

import dataclasses
import tracemalloc
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import handmodel as hm
from handmodel import _linalg
from handmodel.designs import softhand
from handmodel.estimation.streaming import StreamingEstimator
from handmodel.model.backends import planar as _planar

ROOT = Path(__file__).resolve().parent.parent
P = softhand.DEFAULTS
TOL = 1e-12


# ---------------------------------------------------------------------- designs
def _shipped_urdf_fingers() -> list[tuple[str, hm.Finger]]:
    """Every file in urdf/ that loads as a single finger."""
    out = []
    for path in sorted((ROOT / "urdf").glob("*.urdf")):
        try:
            out.append((path.name, hm.Finger.from_urdf(path)))
        except hm.FingerError:  # a hand or gripper: several fingers
            continue
    return out


def _designs() -> list[tuple[str, hm.Finger]]:
    return [
        ("softhand_finger(3)", softhand.finger()),
        ("softhand_finger(2)", softhand.finger(2)),
        ("softhand_finger(4)", softhand.finger(4)),
        ("softhand_finger(rolling=False)", softhand.finger(3, rolling=False)),
        *_shipped_urdf_fingers(),
    ]


def _f(x) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.atleast_1d(x))


def _random_chain_urdf(rng: np.random.Generator, phalanges: int = 3) -> str:
    """A planar finger with everything a URDF can throw at the compiler: a rotated and
    offset mount, joint frames with random rotations and offsets (all axes parallel in
    the base frame, with random signs), rolling joints whose twin is a mimic with a
    multiplier and an offset, fixed pads merged into the phalanx bodies, COM offsets."""
    z = rng.normal(size=3)
    z /= np.linalg.norm(z)
    lines = ['<?xml version="1.0"?>', '<robot name="random_chain">']

    def box_link(name, size, mass, com):
        geo = f'<geometry><box size="{_f(size)}"/></geometry>'
        inertial = (
            f'<inertial><origin xyz="{_f(com)}" rpy="{_f(rng.uniform(-1, 1, 3))}"/>'
            f'<mass value="{mass:.17g}"/>'
            '<inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>'
        )
        return (
            f'<link name="{name}">{inertial}<visual><geometry>'
            f'<box size="{_f(size)}"/></geometry></visual><collision>{geo}</collision></link>'
        )

    def joint(name, jtype, parent, child, xyz, rpy, axis=None, mimic=None):
        out = [
            f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>'
        ]
        if axis is not None:
            out.append(f'<axis xyz="{_f(axis)}"/>')
            out.append('<limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>')
        if mimic is not None:
            out.append(
                f'<mimic joint="{mimic[0]}" multiplier="{mimic[1]:.17g}" '
                f'offset="{mimic[2]:.17g}"/>'
            )
        out.append("</joint>")
        return "".join(out)

    lines.append(box_link("base", [0.01, 0.01, 0.01], 0.05, [0, 0, 0]))
    W = np.eye(3)  # base-frame rotation of the current link frame, all joints at zero
    rpy = rng.uniform(-np.pi, np.pi, 3)
    lines.append('<link name="mount"/>')
    lines.append(joint("mount_joint", "fixed", "base", "mount", rng.uniform(-0.02, 0.02, 3), rpy))
    W = W @ pin.rpy.rpyToMatrix(*rpy)
    parent = "mount"
    for i in range(phalanges):
        rpy = rng.uniform(-np.pi, np.pi, 3)
        xyz = rng.uniform(0.01, 0.03, 3) * rng.choice([-1, 1], 3)
        Wj = W @ pin.rpy.rpyToMatrix(*rpy)
        axis = Wj.T @ (rng.choice([-1.0, 1.0]) * z)
        name = f"j{i}"
        link = f"phalanx{i}"
        if i % 2 == 0:  # rolling joint: two halves and a massless virtual link
            virt = f"virtual{i}"
            lines.append(joint(name, "revolute", parent, virt, xyz, rpy, axis))
            lines.append(f'<link name="{virt}"/>')
            rpy2 = rng.uniform(-np.pi, np.pi, 3)
            Wj = Wj @ pin.rpy.rpyToMatrix(*rpy2)
            axis2 = Wj.T @ (rng.choice([-1.0, 1.0]) * z)
            mimic = (name, rng.uniform(0.5, 1.5), rng.uniform(-0.2, 0.2))
            lines.append(
                joint(f"{name}_twin", "revolute", virt, link, rng.uniform(0.005, 0.015, 3), rpy2,
                      axis2, mimic)
            )  # fmt: skip
        else:
            lines.append(joint(name, "continuous", parent, link, xyz, rpy, axis))
        mass, com = rng.uniform(0.005, 0.02), rng.uniform(-0.01, 0.01, 3)
        lines.append(box_link(link, [0.02, 0.01, 0.01], mass, com))
        pad = f"pad{i}"
        lines.append(box_link(pad, [0.005] * 3, rng.uniform(0.001, 0.005), [0.001, 0, 0]))
        lines.append(
            joint(f"{pad}_joint", "fixed", link, pad, rng.uniform(-0.01, 0.01, 3),
                  rng.uniform(-np.pi, np.pi, 3))
        )  # fmt: skip
        W = Wj
        parent = link
    lines.append('<link name="tip"/>')
    lines.append(joint("tip_joint", "fixed", parent, "tip", [0.02, 0.004, -0.003], [0, 0, 0]))
    lines.append("</robot>")
    return "\n".join(lines)


def _random_finger(seed: int, phalanges: int = 3, contacts: bool = False) -> hm.Finger:
    rng = np.random.default_rng(seed)
    robot = hm.description.load(_random_chain_urdf(rng, phalanges), from_string=True)
    given = None
    if contacts:  # arbitrary contact points and directions in the link frames
        given = {
            f"phalanx{i}": (rng.uniform(-0.01, 0.02, 3), rng.normal(size=3))
            for i in range(phalanges)
        }
    return hm.Finger.from_description(robot, given)


def _random_fingers():
    return [
        ("random chain 3", _random_finger(1)),
        ("random chain 4, contacts", _random_finger(2, 4, contacts=True)),
        ("random chain 2, contacts", _random_finger(3, 2, contacts=True)),
    ]


ALL = _designs() + _random_fingers()
IDS = [name for name, _ in ALL]


def _postures(finger: hm.Finger, rng, count: int = 40) -> np.ndarray:
    lo = np.where(np.isfinite(finger.lower), finger.lower, -1.5)
    hi = np.where(np.isfinite(finger.upper), finger.upper, 1.5)
    return rng.uniform(lo - 0.3, hi + 0.3, size=(count, finger.n))  # beyond the limits too


# ---------------------------------------------------------------------- batch = Pinocchio
@pytest.mark.parametrize(("name", "finger"), ALL, ids=IDS)
def test_compiled_for_every_design(name, finger):
    assert isinstance(finger.backend, _planar.PlanarChain), finger.planar_reason
    assert finger.backend.gravity_ok


@pytest.mark.parametrize(("name", "finger"), ALL, ids=IDS)
def test_kinematics_equal_pinocchio(name, finger, rng):
    q = _postures(finger, rng)
    got = finger.kinematics(q, backend="planar")
    ref = finger.kinematics(q, backend="pinocchio")
    few = finger.kinematics(q[:5], backend="planar")  # features by one cosine per level
    for a, b, c in zip(got, ref, few):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL)
        np.testing.assert_allclose(c, b[:5], rtol=0, atol=TOL)


@pytest.mark.parametrize(("name", "finger"), ALL, ids=IDS)
def test_contact_frames_and_reduced_jacobian_equal_pinocchio(name, finger, rng):
    q = _postures(finger, rng)
    for a, b in zip(
        finger.contact_frames(q, backend="planar"), finger.contact_frames(q, backend="pinocchio")
    ):
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL)
    A = finger.reduced_jacobian(q)
    np.testing.assert_allclose(A, finger.reduced_jacobian(q, backend="pinocchio"), atol=TOL)
    assert A.shape == (len(q), finger.n, finger.m)
    one = finger.reduced_jacobian(q[3])
    assert one.shape == (finger.n, finger.m)
    np.testing.assert_allclose(one, A[3], atol=TOL)


@pytest.mark.parametrize(("name", "finger"), ALL, ids=IDS)
def test_gravity_equals_compute_generalized_gravity(name, finger, rng):
    q = _postures(finger, rng)
    # Pinocchio's computeGeneralizedGravity, projected by S^T, one sample at a time
    ref = np.empty((len(q), finger.n))
    model = finger.model.copy()
    data = model.createData()
    gs = rng.normal(size=(len(q), 3)) * 9.81
    for s, qf in enumerate(finger.full_configuration(q)):
        model.gravity.linear = gs[s]
        ref[s] = finger.S.T @ pin.computeGeneralizedGravity(model, data, qf)
    scale = max(1.0, float(np.abs(ref).max()))
    np.testing.assert_allclose(finger.gravity(q, gs), ref, rtol=0, atol=TOL * scale)
    # one gravity vector for every sample (folded into the compiled map)
    g = np.array([0.5, -1.0, -9.81])
    np.testing.assert_allclose(
        finger.gravity(q, g),
        finger.gravity(q, np.tile(g, (len(q), 1)), backend="pinocchio"),
        rtol=0,
        atol=TOL * scale,
    )


def test_gravity_is_the_gradient_of_the_potential_energy(rng):
    """G = dV/dq with V = -M g . com(q): central differences of Pinocchio's centre of
    mass, an independent route from the compiled COM Jacobians."""
    finger = _random_finger(4)
    model, data = finger.model, finger.model.createData()
    g = np.array([1.0, 2.0, -9.81])

    def V(q):  # data.mass[0]: the mass of every moving body (the base link excluded)
        com = pin.centerOfMass(model, data, finger.full_configuration(q))
        return -data.mass[0] * g @ com

    h = 1e-6
    for q in rng.uniform(-1, 1, size=(5, finger.n)):
        fd = np.array([(V(q + h * e) - V(q - h * e)) / (2 * h) for e in np.eye(finger.n)])
        np.testing.assert_allclose(finger.gravity(q, g, backend="planar"), fd, atol=1e-8)


def test_contact_jacobians_are_derivatives_of_the_contact_points(rng):
    finger = _random_finger(5, 4, contacts=True)
    h = 1e-6
    q = rng.uniform(-1, 1, size=(3, finger.n))
    _, _, J = finger.contact_frames(q, backend="planar")
    for i, e in enumerate(np.eye(finger.n)):
        plus, _, _ = finger.contact_frames(q + h * e, backend="planar")
        minus, _, _ = finger.contact_frames(q - h * e, backend="planar")
        np.testing.assert_allclose(J[..., i], (plus - minus) / (2 * h), atol=1e-9)


def test_closed_form_equals_compiled_softhand(rng):
    """The paper's eq. (22)-(23) (corrected a23) against the compiled generic path."""
    finger = softhand.finger()
    h = rng.uniform(0, np.pi / 4, size=(50, 3))
    np.testing.assert_allclose(
        finger.reduced_jacobian(h), softhand.closed_form_jacobian(2 * h), rtol=0, atol=1e-13
    )


# ---------------------------------------------------------------------- fallback
def test_axis_off_parallel_falls_back_to_pinocchio(rng):
    """An axis 1e-8 rad off parallel passes the planarity check but is not compiled: the
    finger keeps working through Pinocchio and says why."""
    text = softhand.finger_urdf(3).replace(
        '<axis xyz="0 -1 0"/>', '<axis xyz="1.0000e-8 -1 0"/>', 3
    )  # the first three revolute joints tilted
    finger = hm.Finger.from_description(hm.description.load(text, from_string=True))
    assert finger.backend is finger.reference
    assert "not parallel" in finger.planar_reason
    q = rng.uniform(0, 0.7, size=(4, 3))
    np.testing.assert_allclose(
        finger.reduced_jacobian(q), finger.reduced_jacobian(q, backend="pinocchio"), atol=0
    )
    with pytest.raises(hm.FingerError, match="no compiled planar model"):
        finger.kinematics(q, backend="planar")
    with pytest.raises(hm.ParameterError, match="unknown backend"):
        softhand.finger().gravity(q, backend="fast")
    with pytest.raises(hm.FingerError, match="no compiled planar model"):
        StreamingEstimator(hm.ContactEstimator(finger, transmission=P.r))


# ---------------------------------------------------------------------- estimator
def _without_compiled(finger: hm.Finger) -> hm.Finger:
    """The same finger with the per-sample Pinocchio path only."""
    return hm.Finger.from_description(
        finger.robot,
        {c.link: (c.point, c.direction) for c in finger.contacts},
        backend="pinocchio",
    )


@pytest.mark.parametrize(
    "finger", [softhand.finger(), _random_finger(6, contacts=True)], ids=["softhand", "random"]
)
def test_estimator_batch_equals_pinocchio_path(finger, rng):
    ref_finger = _without_compiled(finger)
    n = finger.n
    q = _postures(finger, rng, 60)
    f = rng.uniform(1, 20, len(q))
    field = hm.LinearSpring(np.full(n, 0.05), np.full(n, 0.1))
    for g in (None, (0.0, 0.0, -9.81), rng.normal(size=(len(q), 3))):
        a = hm.ContactEstimator(finger, field, np.full(n, 0.01)).build(q, f, g)
        b = hm.ContactEstimator(ref_finger, field, np.full(n, 0.01)).build(q, f, g)
        for fld in dataclasses.fields(a):
            x, y = getattr(a, fld.name), getattr(b, fld.name)
            if fld.name == "condition":
                np.testing.assert_allclose(x, y, rtol=1e-9)
            elif isinstance(x, np.ndarray):
                np.testing.assert_allclose(x, y, rtol=0, atol=TOL, err_msg=fld.name)


def test_chunked_build_and_solve_give_the_same_results(monkeypatch, rng):
    finger = softhand.finger()
    est = hm.ContactEstimator(finger, P.ligament(), P.r)
    q = rng.uniform(0, 0.8, size=(103, 3))
    f = rng.uniform(1, 10, len(q))
    g = rng.normal(size=(len(q), 3))
    whole = est.estimate(q, f, g)
    monkeypatch.setattr(_planar, "CHUNK", 7)
    monkeypatch.setattr(_linalg, "CHUNK", 5)
    pieces = est.estimate(q, f, g)
    for fld in dataclasses.fields(whole):
        x = getattr(whole, fld.name)
        if isinstance(x, np.ndarray):
            # chunks of up to 16 samples take one cosine per level instead of angle
            # addition: equal to round-off
            np.testing.assert_allclose(getattr(pieces, fld.name), x, rtol=1e-12, atol=1e-14)


def _build_working_memory(est, N: int, rng) -> tuple[int, int]:
    """(peak traced bytes during build minus what the problem keeps, bytes kept)."""
    q = rng.uniform(0, 0.8, size=(N, 3))
    f = rng.uniform(1, 10, N)
    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        problem = est.build(q, f, (0.0, 0.0, -9.81))
        kept, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    del problem
    return peak - kept, kept - base


def test_build_memory_stays_below_two_jacobian_sized_arrays(rng):
    """Chunking: beyond the returned arrays, build's working memory grows by less than
    two N x n x m arrays per sample (the contact Jacobians alone, (N, m, 3, n), are
    three; the rest is N x n temporaries of the elastic field, tau and the limits)."""
    est = hm.ContactEstimator(softhand.finger(), P.ligament(), P.r)
    small, kept_small = _build_working_memory(est, 20_000, rng)
    large, kept_large = _build_working_memory(est, 80_000, rng)
    assert kept_large > 3.5 * kept_small  # the outputs do grow linearly
    per_sample = (large - small) / 60_000
    assert per_sample < 2 * 3 * 3 * 8  # bytes: two N x n x m float arrays


# ---------------------------------------------------------------------- small matrices
def _svd_condition(A):
    sv = np.linalg.svd(A, compute_uv=False)
    with np.errstate(divide="ignore"):
        return np.where(sv[:, -1] > 0, sv[:, 0] / sv[:, -1], np.inf)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_condition_numbers_equal_svd(n, rng):
    A = rng.normal(size=(3000, n, n))
    Q1, _ = np.linalg.qr(rng.normal(size=(500, n, n)))
    Q2, _ = np.linalg.qr(rng.normal(size=(500, n, n)))
    cases = [A, np.triu(A), np.tril(A), Q1]
    for spectrum in ([1, 1, 0.5, 0.5], [1, 1 + 1e-9, 1, 1], [1, 1e-3, 1e-6, 1e-7], [5, 1, 1, 1]):
        s = np.array(spectrum[:n], float)
        cases.append(Q1 * s @ Q2)  # known singular values, clustered or spread
    for M in cases:
        ref = _svd_condition(M)
        got = _linalg.condition(M)
        # both carry an error of order eps * cond
        np.testing.assert_allclose(got, ref, rtol=1e-13 * max(1.0, float(ref.max())) + 1e-13)
    S = rng.normal(size=(4, n, n))
    S[:, :, 0] = 0.0  # exactly singular
    assert np.all(np.isinf(_linalg.condition(S)))


def test_solve_square_matches_lapack_and_handles_singular(rng):
    for n in (1, 2, 3, 5):
        A = rng.normal(size=(200, n, n)) + 3 * np.eye(n)
        b = rng.normal(size=(200, n))
        for M in (A, np.triu(A), np.tril(A)):
            x = _linalg.solve_square(M, b)
            np.testing.assert_allclose(np.einsum("nij,nj->ni", M, x), b, atol=1e-12)
        M = np.triu(A)
        M[:3, -1, -1] = 0.0  # exactly singular samples: minimum-norm solutions
        x = _linalg.solve_square(M, b)
        np.testing.assert_allclose(x[:3], np.einsum("nij,nj->ni", np.linalg.pinv(M[:3]), b[:3]))
        np.testing.assert_allclose(x[3:], np.linalg.solve(M[3:], b[3:, :, None])[..., 0])


# ---------------------------------------------------------------------- streaming
def _stream_vs_batch(est: hm.ContactEstimator, q, f, g):
    stream = StreamingEstimator(est)
    batch = est.estimate(q, f, g)
    for s in range(len(q)):
        gs = None if g is None else (g if np.ndim(g) == 1 else g[s])
        forces = stream.update(q[s], f[s], gs)
        scale = max(1.0, float(np.abs(batch.raw[s]).max()))
        np.testing.assert_allclose(forces, batch.forces[s], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(stream.raw, batch.raw[s], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(stream.tau, batch.tau[s], rtol=0, atol=1e-15)
        np.testing.assert_allclose(stream.A, est.build(q[s], f[s]).A[0], rtol=0, atol=1e-15)
        assert stream.valid() == bool(batch.valid[s])
        assert stream.condition() == pytest.approx(batch.condition[s], rel=1e-12)
    return stream


def test_streaming_equals_batch_softhand(rng):
    finger = softhand.finger()
    est = hm.ContactEstimator(finger, P.ligament(), P.r)
    q = rng.uniform(-0.1, 0.9, size=(40, 3))  # some outside the limits
    f = rng.uniform(0, 10, len(q))
    _stream_vs_batch(est, q, f, np.array([0.0, 0.0, -9.81]))
    _stream_vs_batch(est, q, f, rng.normal(size=(len(q), 3)))
    stream = _stream_vs_batch(est, q, f, None)
    out = stream.update(list(q[0]), 5.0)  # lists are fine; the buffer is returned
    assert out is stream.forces
    for bad, match in (([0.1, 0.2], "shape"), ([0.1, np.nan, 0.2], "non-finite")):
        with pytest.raises(hm.InputError, match=match):
            stream.update(bad, 1.0)
    with pytest.raises(hm.InputError, match="f must be finite"):
        stream.update(q[0], np.inf)
    with pytest.raises(hm.InputError, match="g must have shape"):
        stream.update(q[0], 1.0, g=[0.0, -9.81])


def test_streaming_equals_batch_random_chain_and_full_map(rng):
    finger = _random_finger(7, 3, contacts=True)
    est = hm.ContactEstimator(finger, hm.LinearSpring([0.1, 0.2, 0.3]), [0.01, 0.02, 0.01])
    q = rng.uniform(-1, 1, size=(30, 3))
    _stream_vs_batch(est, q, rng.uniform(1, 10, 30), rng.normal(size=(30, 3)))
    # a square but not triangular map: each phalanx moved by both coordinates
    names = [f"softhand_finger_phalanx{i}_joint" for i in (1, 2)]
    full = hm.Finger.from_description(
        hm.description.load(softhand.finger_urdf(2), from_string=True),
        coupling={f"{names[0]}_mimic": names[1], f"{names[1]}_mimic": names[0]},
    )
    pattern = full.backend.contact_matrices(
        full.contact_points_local, full.contact_directions_local
    )["pattern"]
    assert pattern.all()
    est = hm.ContactEstimator(full, hm.LinearSpring(0.05), [0.01, 0.01], method="paper")
    q = rng.uniform(0, 0.7, size=(30, 2))
    stream = _stream_vs_batch(est, q, rng.uniform(1, 10, 30), None)
    assert stream._order == ""


def test_streaming_nnls_and_non_streamable_methods(rng):
    finger = softhand.finger()
    est = hm.ContactEstimator(finger, P.ligament(), P.r, method="nnls")
    q = rng.uniform(0, 0.7, size=(10, 3))
    _stream_vs_batch(est, q, rng.uniform(1, 10, 10), None)
    with pytest.raises(hm.ParameterError, match="cannot be streamed"):
        StreamingEstimator(hm.ContactEstimator(finger, P.ligament(), P.r, method="pinv"))


def test_streaming_substitution_orders(rng):
    """Back and forward substitution and elimination on the same random systems."""
    stream = StreamingEstimator(hm.ContactEstimator(softhand.finger(), None, P.r))
    for order, M in (("upper", np.triu), ("lower", np.tril), ("", lambda a: a)):
        stream._order = order
        for _ in range(20):
            A = M(rng.normal(size=(3, 3)) + 3 * np.eye(3))
            t = rng.normal(size=3)
            x = stream._solve_square(A.reshape(-1).tolist(), t.tolist())
            np.testing.assert_allclose(x, np.linalg.solve(A, t), rtol=1e-12, atol=1e-14)
    assert stream._solve_square([1.0, 2.0, 3.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0], [1, 1, 1]) is None


def test_compiled_model_that_disagrees_with_pinocchio_is_not_used(monkeypatch, rng):
    robot = hm.description.load(softhand.finger_urdf(3), from_string=True)
    monkeypatch.setattr(_planar, "CHECK_TOL", -1.0)  # nothing can agree
    finger = hm.Finger.from_description(robot)
    assert finger.backend is finger.reference
    assert "differ from Pinocchio" in finger.planar_reason
    monkeypatch.undo()
    # gravity alone disagreeing: kinematics stay compiled, gravity goes to Pinocchio
    real = _planar.PlanarChain.gravity
    monkeypatch.setattr(_planar.PlanarChain, "gravity", lambda self, q, g: real(self, q, g) + 1)
    finger = hm.Finger.from_description(robot)
    monkeypatch.undo()
    assert isinstance(finger.backend, _planar.PlanarChain) and not finger.backend.gravity_ok
    q = rng.uniform(0, 0.7, size=(3, 3))
    np.testing.assert_allclose(
        finger.gravity(q), finger.gravity(q, backend="pinocchio"), rtol=0, atol=0
    )
    with pytest.raises(hm.FingerError, match="gravity differs"):
        finger.gravity(q, backend="planar")
    est = hm.ContactEstimator(finger, P.ligament(), P.r)
    with pytest.raises(hm.FingerError, match="gravity is not compiled"):
        StreamingEstimator(est).update(q[0], 5.0, (0, 0, -9.81))
    ref = hm.ContactEstimator(_without_compiled(finger), P.ligament(), P.r)
    np.testing.assert_allclose(
        est.estimate(q, 5.0, (0, 0, -9.81)).forces,
        ref.estimate(q, 5.0, (0, 0, -9.81)).forces,
        atol=1e-12,
    )
