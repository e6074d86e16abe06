"""Fig. 3 of the paper: the naive pseudo-inverse estimate puts forces off the finger.

A 3-DoF finger of equal 40 mm phalanges (pin joints) wraps a sphere; the medial and
distal phalanges push on it with 1 N each. The paper's estimator (eq. 19) recovers both
forces; the minimum-norm wrench estimate (eq. 6, moments scaled by lc = 40 mm) does not,
and two of its lines of action miss their phalanx bodies (collision boxes). A table over
lc follows: the verdict depends on it.

Run: ``python examples/fig3_pinv_failure.py --out out/fig3`` (writes fig3.png, fig3.json).
"""

import argparse

import numpy as np

from handmodel.paper import fig3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/fig3", help="output folder")
    args = ap.parse_args()
    res = fig3.fig3_case()
    print(f"joint angles [deg]: {np.degrees(res.q).round(2).tolist()}, L = {res.L} m")
    print(f"{'phalanx':<10}{'true [N]':>10}{'eq. 19 [N]':>12}{'naive |F| [N]':>15}"
          f"{'crossing [mm]':>15}{'gap [mm]':>10}{'off':>6}")  # fmt: skip
    for k, name in enumerate(fig3.PHALANX_NAMES):
        print(
            f"{name:<10}{res.true_forces[k]:>10.3f}{res.paper[k]:>12.3f}"
            f"{res.pinv_magnitudes[k]:>15.3f}{1e3 * res.pinv_offset[k]:>15.1f}"
            f"{1e3 * res.pinv_gap[k]:>10.1f}{res.pinv_off_phalanx[k]!s:>6}"
        )
    print("crossing: where the naive force's line of action meets the phalanx axis, from the")
    print(f"midpoint toward the tip; the phalanx spans +-{1e3 * res.L / 2:.0f} mm; gap: from the")
    print(f"line of action to the phalanx's collision box; lc = {1e3 * res.lc:g} mm\n")
    print(fig3.lc_table(fig3.fig3_lc_sweep()))
    for path in fig3.write_fig3(res, args.out):
        print("wrote", path)


if __name__ == "__main__":
    main()
