"""The fused compiled "paper" estimate equals the NumPy path and Pinocchio's, and falls
back to NumPy wherever it does not apply."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from test_hand import _toy_hand_urdf
from test_planar_batch import _random_finger

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation import fused
from handmodel.model.hand import Hand

pytest.importorskip("numba")

ROOT = Path(__file__).resolve().parent.parent
P = softhand.DEFAULTS
TOL = 1e-12


def _shipped() -> list[tuple[str, hm.Finger]]:
    """Every finger of every bundled URDF: single fingers, and a hand's fingers."""
    out = []
    for path in sorted((ROOT / "urdf").glob("*.urdf")):
        try:
            out.append((path.name, hm.Finger.from_urdf(path)))
        except hm.FingerError:  # a hand or gripper: each of its fingers
            hand = Hand.from_urdf(path)
            out += [(f"{path.name}:{k}", fi) for k, fi in hand.fingers.items()]
    return out


def _held() -> list[tuple[str, hm.Finger]]:
    """The fingers of a hand whose abduction joints are held off zero by the synergy."""
    robot = hm.description.load(_toy_hand_urdf(), from_string=True)
    hand = Hand.from_description(robot, locked={"toy_synergy_joint": 0.5})
    return [(f"held joints:{k}", fi) for k, fi in hand.fingers.items()]


def _rounded() -> list[tuple[str, hm.Finger]]:
    """The bundled finger with its joint axes written with a 1e-13 rounding error."""
    text = softhand.finger_urdf(3).replace('<axis xyz="0 -1 0"/>', '<axis xyz="1e-13 -1 0"/>')
    return [
        ("rounded axes", hm.Finger.from_description(hm.description.load(text, from_string=True)))
    ]


FINGERS = [
    *_shipped(),
    ("softhand_finger(2)", softhand.finger(2)),
    ("softhand_finger(4)", softhand.finger(4)),
    ("softhand_finger(rolling=False)", softhand.finger(3, rolling=False)),
    *_held(),
    *_rounded(),
    ("random chain 3", _random_finger(1)),
    ("random chain 4, contacts", _random_finger(2, 4, contacts=True)),
    ("random chain 2, contacts", _random_finger(3, 2, contacts=True)),
]
IDS = [name for name, _ in FINGERS]


def _fields(n: int) -> list:
    return [
        None,
        hm.SoftHandLigament(P.k[0], P.P[0], P.R, P.beta, P.ks),  # one value for all
        hm.LinearSpring(np.linspace(0.02, 0.08, n), np.linspace(-0.1, 0.2, n)),
        hm.CustomField(lambda q: 0.03 * np.sin(q) + 0.01, n),
    ]


def _postures(finger: hm.Finger, rng, count: int) -> np.ndarray:
    lo = np.where(np.isfinite(finger.lower), finger.lower, -1.5)
    hi = np.where(np.isfinite(finger.upper), finger.upper, 1.5)
    return rng.uniform(lo - 0.3, hi + 0.3, size=(count, finger.n))  # beyond the limits too


def _assert_same(a: hm.Estimate, b: hm.Estimate, rel: float = TOL) -> None:
    """Every field equal: flags exactly, numbers to ``rel`` of their scale."""
    for fld in dataclasses.fields(a):
        x, y = getattr(a, fld.name), getattr(b, fld.name)
        if not isinstance(x, np.ndarray | np.generic):
            assert x == y, fld.name
            continue
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape, fld.name
        if x.dtype == bool:
            np.testing.assert_array_equal(x, y, err_msg=fld.name)
        elif fld.name == "condition":
            np.testing.assert_allclose(x, y, rtol=1e-9, err_msg=fld.name)
        else:
            scale = max(1.0, float(np.abs(y[np.isfinite(y)]).max(initial=0.0)))
            np.testing.assert_allclose(x, y, rtol=0, atol=rel * scale, err_msg=fld.name)


@pytest.mark.parametrize(("name", "finger"), FINGERS, ids=IDS)
def test_fused_equals_numpy_path(name, finger, rng):
    n = finger.n
    q = _postures(finger, rng, 700)  # more than one parallel block
    f = rng.uniform(0.5, 20.0, len(q))
    gravities = [None, (0.3, -2.0, -9.81), rng.normal(size=(len(q), 3))]
    for field in _fields(n):
        fast = hm.ContactEstimator(finger, field, np.full(n, 0.01), kernel="auto")
        slow = hm.ContactEstimator(finger, field, np.full(n, 0.01), kernel="numpy")
        if fused.unsupported_reason(fast):
            assert fast.kernel == "numpy" and fast.kernel_reason
            continue
        assert fast.kernel == "numba" and fast.kernel_reason == ""
        for g in gravities:
            if g is not None and not finger.backend.gravity_ok:
                continue
            _assert_same(fast.estimate(q, f, g), slow.estimate(q, f, g))


def test_every_square_shipped_finger_runs_the_kernel():
    """The kernel is not silently skipped: each square planar finger uses it."""
    ran = [name for name, fi in FINGERS if fi.n == fi.m]
    assert len(ran) >= 12
    for name, fi in FINGERS:
        est = hm.ContactEstimator(fi, None, np.full(fi.n, 0.01))
        assert (est.kernel == "numba") == (fi.n == fi.m), (name, est.kernel_reason)


@pytest.mark.parametrize(
    ("name", "finger"),
    [FINGERS[IDS.index(k)] for k in ("softhand_finger.urdf", "random chain 4, contacts")],
    ids=["softhand", "random chain 4"],
)
def test_fused_equals_pinocchio(name, finger, rng):
    """Against the per-sample Pinocchio path, an independent evaluation of J_r^T and G."""
    ref = hm.Finger.from_description(
        finger.robot,
        {c.link: (c.point, c.direction) for c in finger.contacts},
        backend="pinocchio",
    )
    q = _postures(finger, rng, 80)
    f = rng.uniform(1.0, 10.0, len(q))
    field = hm.LinearSpring(np.full(finger.n, 0.05), np.full(finger.n, 0.1))
    for g in (None, (0.0, 0.0, -9.81), rng.normal(size=(len(q), 3))):
        fast = hm.ContactEstimator(finger, field, np.full(finger.n, 0.01))
        pin = hm.ContactEstimator(ref, field, np.full(finger.n, 0.01))
        assert fast.kernel == "numba" and pin.kernel == "numpy"
        a, b = fast.estimate(q, f, g), pin.estimate(q, f, g)
        # forces are A^-1 tau: the maps' 1e-12 agreement grows with the condition number
        for name in ("tau", "points", "directions"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=TOL)
        scale = np.maximum(1.0, np.abs(b.raw).max()) * b.condition[:, None]
        assert np.all(np.abs(a.raw - b.raw) <= TOL * scale)
        np.testing.assert_allclose(a.condition, b.condition, rtol=1e-9)
        np.testing.assert_array_equal(a.valid, b.valid)


def test_softhand_recovers_known_forces_exactly(rng):
    """Torques built from known forces and the hand-derived Jacobian (eq. 22-23) give
    those forces back to 1e-12 N."""
    finger = softhand.finger()
    h = rng.uniform(0.05, 0.7, (500, 3))
    lam = rng.uniform(0.0, 2.0, (500, 3))
    tau = np.einsum("nij,nj->ni", softhand.closed_form_jacobian(2 * h), lam)
    f = rng.uniform(2.0, 10.0, 500)
    E = f[:, None] * np.asarray(P.r) - tau  # springs that leave r f - E = J_r^T lambda
    est = hm.ContactEstimator(finger, hm.CustomField(lambda q: E, 3), P.r)
    assert est.kernel == "numba"
    np.testing.assert_allclose(est.estimate(h, f).forces, lam, rtol=0, atol=1e-12)


def test_singular_samples_take_the_numpy_pseudo_inverse(rng):
    """A contact on its own joint axis has no moment there: the map is exactly singular,
    and those samples get the NumPy path's minimum-norm solution and flags."""
    finger = hm.Finger.from_urdf(ROOT / "urdf" / "openhand_finger.urdf")
    c = finger.contacts
    on_axis = {c[0].link: (c[0].point, c[0].direction), c[1].link: (np.zeros(3), c[1].direction)}
    sing = hm.Finger.from_description(finger.robot, on_axis)
    q = _postures(sing, rng, 50)
    fast = hm.ContactEstimator(sing, None, np.full(sing.n, 0.01))
    slow = hm.ContactEstimator(sing, None, np.full(sing.n, 0.01), kernel="numpy")
    assert fast.kernel == "numba"
    a, b = fast.estimate(q, 3.0), slow.estimate(q, 3.0)
    assert np.all(np.isinf(b.condition)) and not np.any(b.valid)
    _assert_same(a, b)


def test_single_sample_and_copies_with_new_parameters(rng):
    finger = softhand.finger()
    est = hm.ContactEstimator(finger, P.ligament(), P.r)
    ref = hm.ContactEstimator(finger, P.ligament(), P.r, kernel="numpy")
    q = rng.uniform(0.1, 0.6, 3)
    a, b = est.estimate(q, 5.0, (0, 0, -9.81)), ref.estimate(q, 5.0, (0, 0, -9.81))
    assert a.forces.shape == (3,) and a.valid.shape == ()
    _assert_same(a, b)
    # a copy with another field (as the uncertainty module makes) is not served stale
    est.estimate(q[None], 5.0)
    other = copy.copy(est)
    other.elastic = P.ligament().with_parameters(k=np.asarray(P.k) * 2)
    ref.elastic = other.elastic
    _assert_same(other.estimate(q, 5.0), ref.estimate(q, 5.0))


def test_kernel_choice_and_errors(monkeypatch):
    finger = softhand.finger()
    with pytest.raises(hm.ParameterError, match="unknown kernel 'gpu'"):
        hm.ContactEstimator(finger, None, P.r, kernel="gpu")
    with pytest.raises(hm.ParameterError, match="computes the 'paper' method, not 'nnls'"):
        hm.ContactEstimator(finger, None, P.r, method="nnls", kernel="numba")
    est = hm.ContactEstimator(finger, None, P.r, method="nnls")
    assert est.kernel == "numpy" and "'nnls'" in est.kernel_reason
    slow = hm.Finger.from_urdf(softhand.BUNDLED_URDF, backend="pinocchio")
    est = hm.ContactEstimator(slow, None, P.r)
    assert est.kernel == "numpy" and "no compiled planar model" in est.kernel_reason
    linkage = hm.Finger.from_urdf(ROOT / "urdf" / "linkage_finger.urdf")
    if linkage.n != linkage.m:
        est = hm.ContactEstimator(linkage, None, np.full(linkage.n, 0.01))
        assert est.kernel == "numpy" and "not square" in est.kernel_reason

    def missing():
        raise ImportError("No module named 'numba'")

    monkeypatch.setattr(fused, "_kernel_module", missing)
    est = hm.ContactEstimator(finger, None, P.r)
    assert est.kernel == "numpy" and "handmodel[fast]" in est.kernel_reason
    with pytest.raises(hm.OptionalDependencyError, match=r"handmodel\[fast\]"):
        hm.ContactEstimator(finger, None, P.r, kernel="numba")


def test_bad_input_is_rejected_as_by_the_numpy_path():
    est = hm.ContactEstimator(softhand.finger(), P.ligament(), P.r)
    with pytest.raises(hm.InputError, match="q holds a non-finite value"):
        est.estimate([[0.1, np.nan, 0.2]], 5.0)
    with pytest.raises(hm.InputError, match="f must be a scalar or have shape"):
        est.estimate(np.zeros((4, 3)), np.ones(3))
    with pytest.raises(hm.InputError, match="g has 2 rows"):
        est.estimate(np.zeros((4, 3)), 1.0, np.zeros((2, 3)))


def test_stage_and_parallel_block_edges_on_one_and_two_threads(rng):
    """Batches ending inside a stage block (64 samples) and spanning parallel blocks
    (1024) equal the NumPy path, on one and two threads, bit for bit across threads."""
    import numba

    from handmodel.estimation import _paper_kernel

    finger = softhand.finger()
    fast = hm.ContactEstimator(finger, P.ligament(), P.r)
    slow = hm.ContactEstimator(finger, P.ligament(), P.r, kernel="numpy")
    before = numba.get_num_threads()
    sub, block = _paper_kernel.SUB, _paper_kernel.BLOCK
    try:
        for N in (1, sub - 1, sub + 1, block + sub + 3, 2 * block + 1):
            q = _postures(finger, rng, N)
            f = rng.uniform(0.5, 20.0, N)
            g = rng.normal(size=(N, 3))
            runs = []
            for k in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
                numba.set_num_threads(k)
                runs.append(fast.estimate(q, f, g))
                _assert_same(runs[-1], slow.estimate(q, f, g))
            for fld in ("forces", "raw", "tau", "residual", "condition"):
                np.testing.assert_array_equal(getattr(runs[0], fld), getattr(runs[-1], fld))
    finally:
        numba.set_num_threads(before)
