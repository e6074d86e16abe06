"""Other planar under-actuated designs shipped in urdf/: generated files, geometry,
reduced Jacobians against an independent planar derivation, exact estimation."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel import designs

A_LINK, B_LINK = designs.ABILITY_LINKAGE
BUNDLED = designs.URDF_DIR / "softhand_finger.urdf"


@pytest.fixture(scope="module")
def fingers() -> dict[str, hm.Finger]:
    return {f: hm.Finger.from_urdf(designs.URDF_DIR / f) for f in designs.DESIGNS}


def test_shipped_urdfs_are_the_generators_output():
    for fname, gen in designs.DESIGNS.items():
        assert (designs.URDF_DIR / fname).read_text() == gen(), fname


def test_write_urdfs(tmp_path):
    paths = designs.write_urdfs(tmp_path)
    assert sorted(p.name for p in paths) == sorted(designs.DESIGNS)
    for p in paths:
        hm.Finger.from_urdf(p)


def test_sizes_and_lengths(fingers):
    oh = fingers["openhand_finger.urdf"]
    assert (oh.n, oh.m) == (2, 2)
    np.testing.assert_allclose([p.length for p in oh.phalanx_info], [0.050, 0.040])
    four = fingers["four_phalanx_finger.urdf"]
    assert (four.n, four.m) == (4, 4)
    np.testing.assert_allclose([p.length for p in four.phalanx_info], [0.020, 0.015, 0.012, 0.010])
    # each coordinate moves the two halves of its rolling joint
    np.testing.assert_array_equal(four.S.sum(axis=0), [2.0] * 4)
    lk = fingers["linkage_finger.urdf"]
    assert (lk.n, lk.m) == (1, 2)
    np.testing.assert_allclose(lk.S[:, 0], [1.0, A_LINK])
    np.testing.assert_allclose(lk.coupling.c, [0.0, B_LINK])


def test_linkage_relative_angles_and_limits(fingers):
    lk = fingers["linkage_finger.urdf"]
    q1 = np.array([[0.0], [0.5], [2.0]])
    th = lk.relative_angles(q1)
    np.testing.assert_allclose(th[:, 0], q1[:, 0])
    np.testing.assert_allclose(th[:, 1], A_LINK * q1[:, 0] + B_LINK)
    assert lk.upper[0] == pytest.approx(2.0943)
    assert lk.within_limits([1.0]) and not lk.within_limits([2.2])


# ---------------------------------------------------------------------- planar derivation
def _planar_contact_map(segments, contacts):
    """J_r^T from planar geometry alone.

    segments: list of ("joint", angle, coordinate index, multiplier) or ("link", length)
    walked base to tip in the (x, z) flexion plane; a joint turns the frame toward +z.
    contacts: list of (segment index of the phalanx's last joint, distance along it [m]).
    """
    pos, theta = np.zeros(2), 0.0
    axes = []  # (position, coordinate, multiplier)
    frames = []
    for seg in segments:
        if seg[0] == "joint":
            _, angle, k, mult = seg
            axes.append((pos.copy(), k, mult))
            theta += angle
        else:
            pos = pos + seg[1] * np.array([np.cos(theta), np.sin(theta)])
        frames.append((pos.copy(), theta, len(axes)))
    n = max(k for _, k, _ in axes) + 1
    A = np.zeros((n, len(contacts)))
    for j, (seg_idx, dist) in enumerate(contacts):
        start, th, n_axes = frames[seg_idx]
        u = np.array([np.cos(th), np.sin(th)])
        normal = np.array([-np.sin(th), np.cos(th)])
        p = start + dist * u
        for o, k, mult in axes[:n_axes]:
            r = p - o
            A[k, j] += mult * normal @ np.array([-r[1], r[0]])
    return A


def test_openhand_contact_map_closed_form(fingers, rng):
    oh = fingers["openhand_finger.urdf"]
    L1, L2 = 0.050, 0.040
    for _ in range(5):
        q = rng.uniform(0, np.pi / 2, 2)
        want = np.array([[L1 / 2, L1 * np.cos(q[1]) + L2 / 2], [0.0, L2 / 2]])
        np.testing.assert_allclose(oh.reduced_jacobian(q), want, atol=1e-14)


def test_linkage_contact_map_closed_form(fingers, rng):
    lk = fingers["linkage_finger.urdf"]
    L1, L2 = 0.040, 0.035
    for q1 in rng.uniform(0, 2.0, 5):
        q2 = A_LINK * q1 + B_LINK
        want = [[L1 / 2, L1 * np.cos(q2) + L2 / 2 + A_LINK * L2 / 2]]
        np.testing.assert_allclose(lk.reduced_jacobian([q1]), want, atol=1e-14)


def test_four_phalanx_contact_map_planar(fingers, rng):
    four = fingers["four_phalanx_finger.urdf"]
    L, D = [0.020, 0.015, 0.012, 0.010], 0.010
    for _ in range(5):
        h = rng.uniform(0, np.pi / 4, 4)
        segs, contacts = [], []
        for i in range(4):
            segs += [("joint", h[i], i, 1.0), ("link", D), ("joint", h[i], i, 1.0)]
            contacts.append((len(segs) - 1, L[i] / 2))
            segs.append(("link", L[i]))
        want = _planar_contact_map(segs, contacts)
        np.testing.assert_allclose(four.reduced_jacobian(h), want, atol=1e-14)
        assert np.allclose(np.tril(want, -1), 0)  # upper triangular, as eq. (22)


def test_finite_differences(fingers, rng):
    for name, f in fingers.items():
        q = f.lower + (f.upper - f.lower) * rng.uniform(0.2, 0.8, f.n)
        _, _, J = f.contact_frames(q)
        for k in range(f.n):
            e = np.zeros(f.n)
            e[k] = 1e-6
            fd = (f.contact_points(q + e) - f.contact_points(q - e)) / 2e-6
            np.testing.assert_allclose(fd, J[0, :, :, k], atol=1e-9, err_msg=name)


@pytest.mark.parametrize("method", ["paper", "nnls"])
def test_estimator_exact_on_every_design(fingers, rng, method):
    shipped = {**fingers, "softhand_finger.urdf": hm.Finger.from_urdf(BUNDLED)}
    for name, f in shipped.items():
        if f.m != f.n:
            # one coordinate, two phalanges: identifiable on one phalanx only
            f = hm.Finger.from_urdf(
                designs.URDF_DIR / name, phalanges=["linkage_finger_distal_link"]
            )
        r = np.full(f.n, 0.008) * f.S.sum(axis=0)
        q = f.lower + (f.upper - f.lower) * rng.uniform(0.2, 0.8, f.n)
        g = np.array([0.0, 0.0, -9.81])
        lam = rng.uniform(0.2, 2.0, f.m)
        need = f.reduced_jacobian(q) @ lam + f.gravity(q, g)
        tension = 2.0 * np.max(need / r) + 1.0
        spring = hm.LinearSpring((r * tension - need) / q)
        est = hm.ContactEstimator(f, spring, r, method).estimate(q, tension, g)
        np.testing.assert_allclose(est.forces, lam, rtol=1e-9, err_msg=name)
        assert est.valid and not est.ill_conditioned


def test_linkage_full_finger_is_flagged_underdetermined(fingers):
    lk = fingers["linkage_finger.urdf"]
    est = hm.ContactEstimator(lk, None, [0.01]).estimate([0.5], 10.0)
    assert est.ill_conditioned and not est.valid
    assert est.residual_norm < 1e-12  # the minimum-norm forces still explain tau


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lengths": ()}, "at least one"),
        ({"lengths": (0.01, -0.02)}, "lengths must be > 0"),
        ({"lengths": (0.01,), "rolling": True}, "D > 0"),
        ({"lengths": (0.01, 0.01), "couplings": [None]}, "couplings needs 2"),
        ({"lengths": (0.01, 0.01), "couplings": [None, (1, 1.0, 0.0)]}, "earlier joint"),
        ({"lengths": (0.01, 0.01), "limits": [(0, 1)]}, "limits needs 2"),
    ],
)
def test_generator_rejects_bad_input(kwargs, match):
    with pytest.raises(hm.ParameterError, match=match):
        designs.planar_finger_urdf(**kwargs)


def test_custom_finger_example_runs(monkeypatch, capsys):
    import runpy

    script = designs.URDF_DIR.parent / "examples" / "custom_finger.py"
    for fname in designs.DESIGNS:
        monkeypatch.setattr("sys.argv", ["custom_finger.py", str(designs.URDF_DIR / fname)])
        runpy.run_path(str(script), run_name="__main__")
        out = capsys.readouterr().out
        assert "within limits: True" in out, fname
        assert "N m, valid True" in out, fname
        # the table's true and estimated columns agree to the printed digits
        rows = [ln.split() for ln in out.splitlines() if ln.endswith(tuple("0123456789"))]
        pairs = [(float(r[-2]), float(r[-1])) for r in rows if len(r) == 3 and "_link" in r[0]]
        assert pairs and all(abs(a - b) < 1e-4 for a, b in pairs), fname
