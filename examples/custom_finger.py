"""Bring your own finger: load a URDF, check what the library understood, estimate.

Run: ``python examples/custom_finger.py [path/to/finger.urdf] [--hand]``.

Default: the shipped 2-phalanx pin-joint tendon finger ``urdf/openhand_finger.urdf``.
The steps, for any planar under-actuated finger:

1. load it and read back what was understood: phalanges and their lengths, the
   independent coordinates and the coupling ``q_full = S q + c`` (from the ``<mimic>``
   tags), the joint limits;
2. give the model what the URDF cannot hold: spring stiffnesses (here linear springs,
   ``hm.LinearSpring``) and tendon moment arms (generalised force per newton of tendon
   tension, [m]);
3. make a "measurement": solve the quasi-static balance ``r f - E(q) - G(q) = J_r^T
   lambda`` for the posture ``q`` the finger takes under known contact forces (in a
   real setting ``q`` and ``f`` come from the sensors);
4. estimate the contact forces back from ``(q, f)`` and compare.

With ``--hand`` the file is read as a whole hand (``hm.Hand``) and the fingers and held
joints it found are listed instead.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import handmodel as hm
from handmodel._data import bundled


def describe(finger: hm.Finger) -> None:
    print(f"{finger}\n")
    print("phalanges (link, length [mm], contact point in link frame [mm]):")
    for p, c in zip(finger.phalanx_info, finger.contacts):
        print(f"  {p.link:40s} {1e3 * p.length:7.2f}   {np.round(1e3 * c.point, 2)}")
    print("\nindependent coordinates (master joint, limits [rad]):")
    for name, lo, hi in zip(finger.coordinate_names, finger.lower, finger.upper):
        print(f"  {name:40s} [{lo:.3f}, {hi:.3f}]")
    rows = [finger.robot.movable_joints.index(j) for j in finger.joints]
    print("\ncoupling q_joint = S q + c on the finger's joints:")
    for j, i in zip(finger.joints, rows):
        print(f"  {j:40s} S={np.round(finger.S[i], 4)}  c={finger.coupling.c[i]:+.4f}")
    print(f"\nphalanx masses [g]: {np.round(1e3 * finger.masses, 2)}\n")


def balance_posture(finger, spring, r, f, lam, g, q0):
    """The posture where r f - E(q) - G(q) = J_r^T(q) lambda (a simulated measurement)."""
    from scipy.optimize import root

    def residual(q):
        return r * f - spring.torque(q) - finger.gravity(q, g) - finger.reduced_jacobian(q) @ lam

    sol = root(residual, q0)
    if not sol.success:
        raise SystemExit(f"no balance posture found: {sol.message}")
    return sol.x


def run_finger(path: Path) -> None:
    finger = hm.Finger.from_urdf(path)
    if finger.m > finger.n:
        # fewer coordinates than phalanges (a linkage): one contact per coordinate is
        # identifiable; keep the distal ones
        keep = list(finger.phalanges[-finger.n :])
        print(f"{finger.m} phalanges but {finger.n} coordinates: contacts on {keep} only\n")
        finger = hm.Finger.from_urdf(path, phalanges=keep)
    describe(finger)

    # 2. what the URDF does not say (illustrative values)
    rho = 0.006  # tendon radius at every revolute joint [m]
    rows = [finger.robot.movable_joints.index(j) for j in finger.joints]
    r = rho * finger.S[rows].sum(axis=0)  # virtual work: rho * sum of joint rates [m]
    f = 20.0  # tendon force [N]
    span = np.minimum(finger.upper, finger.lower + np.pi / 2) - finger.lower
    # springs that let the free finger close to 70 % of its range under f [N m/rad]
    spring = hm.LinearSpring(r * f / (0.7 * span), q0=finger.lower)
    g = np.array([0.0, 0.0, -9.81])  # palm up [m/s^2]

    # 3. a measurement: true contact forces -> the posture they leave the finger in
    # forces that take at most 40 % of the tendon's torque on any joint, mid-range
    shape = np.linspace(1.0, 0.5, finger.m)
    load = finger.reduced_jacobian(finger.lower + 0.5 * span) @ shape
    lam_true = 0.4 * np.min(r * f / load) * shape  # [N]
    q = balance_posture(finger, spring, r, f, lam_true, g, finger.lower + 0.7 * span)
    print(f"posture under load q = {np.round(q, 4)} rad, within limits: {finger.within_limits(q)}")

    # 4. estimate back
    est = hm.ContactEstimator(finger, spring, r).estimate(q, f, g)
    print(f"\n{'phalanx':40s} {'true [N]':>9s} {'estimate [N]':>13s}")
    for link, t, e in zip(finger.phalanges, lam_true, est.forces):
        print(f"{link:40s} {t:9.4f} {e:13.4f}")
    print(
        f"\ncondition {est.condition:.3g}, residual {est.residual_norm:.2e} N m, valid {est.valid}"
    )


def run_hand(path: Path, package_dirs) -> None:
    hand = hm.Hand.from_urdf(path, package_dirs=package_dirs)
    print(hand, "\n")
    for name, f in hand.fingers.items():
        print(f"{name:10s} n={f.n} phalanges={list(f.phalanges)}")
    print(f"\nheld joints [rad]: {hand.locked}")
    print(f"synergy joints: {hand.synergy_joints}")
    print("synergy ratios [rad per unit of synergy]:")
    for k, v in hand.synergy_ratios().items():
        print(f"  {k:10s} {np.round(v, 4).tolist()}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("urdf", nargs="?", type=Path, default=bundled("openhand_finger.urdf"))
    parser.add_argument("--hand", action="store_true", help="read the file as a whole hand")
    parser.add_argument(
        "--package-dir", action="append", default=[], help="folder for package:// meshes"
    )
    args = parser.parse_args()
    if args.hand:
        run_hand(args.urdf, args.package_dir)
    else:
        run_finger(args.urdf)


if __name__ == "__main__":
    main()
