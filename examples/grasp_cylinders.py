"""The paper's grasp experiments (Fig. 10-11) in MuJoCo: a two-finger SoftHand gripper
closes on a 30 mm rigid, a 60 mm rigid and a 60 mm soft cylinder, each resting free
where the closing fingers find it and placed by them; the estimator sees
only the posture, the tendon force and gravity, and is compared with MuJoCo's contact
forces per phalanx.

Run from the repository root (needs ``pip install -e '.[sim]'``):

    .venv/bin/python examples/grasp_cylinders.py --out grasps_out

It writes grasps_forces.png (Fig. 11 style), grasps_postures.png (Fig. 10 style) and
grasps.json into the folder, and prints the per-object table. The same as
``handmodel reproduce grasps --out grasps_out``.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from handmodel.paper.grasps import reproduce_grasps
from handmodel.sim.mujoco.deformable import placed_rig
from handmodel.sim.mujoco.placed import PLACED_SETTINGS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="grasps_out", help="folder for the PNG and JSON")
    parser.add_argument(
        "--force",
        type=float,
        default=PLACED_SETTINGS.f_final,
        help="final tendon force [N]",
    )
    args = parser.parse_args()
    settings = dataclasses.replace(PLACED_SETTINGS, f_final=args.force)
    result = reproduce_grasps(args.out, settings=settings)

    # One object in detail: where MuJoCo put the contacts, against the midpoints that
    # hypothesis H1* assumes.
    record = placed_rig("rigid60", settings).run().record
    finger = record.fingers()["left"]
    q = record.q[-1, 0]
    origins, rotations, _ = finger.kinematics(q)
    print("\nrigid60, left finger, final posture: contact point along each phalanx")
    for j, ph in enumerate(finger.phalanx_info):
        p = record.point[-1, 0, j]
        if np.any(np.isnan(p)):
            print(f"  {ph.link:<22}   no contact")
            continue
        local = rotations[0, j].T @ (p - origins[0, j])
        along = float((local - ph.start) @ ph.direction)
        print(
            f"  {ph.link:<22} {1e3 * along:6.2f} mm from its joint "
            f"(midpoint {1e3 * ph.length / 2:.2f} mm, length {1e3 * ph.length:.2f} mm)"
        )
    left = result["objects"][1]["fingers"]["left"]
    print(f"  relative error (eq. 21) at the end: {left['relative_error_final']:.3f}")


if __name__ == "__main__":
    main()
