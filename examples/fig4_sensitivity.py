"""Fig. 4 of the paper: how the estimate degrades when forces are not normal (H2*) and
a moment acts (H1*).

Sec. V protocol on a 3-phalanx SoftHand finger: one phalanx at a time pushes with
``F (n + sin(gamma) u)`` plus a moment ``M``; the quasi-static solver finds the posture,
the paper's estimator runs on posture and tendon force, and eq. (21) scores it. Prints
the reading of the paper's ambiguous parameters and our numbers beside the paper's.

Run: ``python examples/fig4_sensitivity.py --out out/fig4 [--quick]``
(writes fig4.png, fig4.json).
"""

import argparse

from handmodel.paper import fig4


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/fig4", help="output folder")
    ap.add_argument("--quick", action="store_true", help="a small grid")
    args = ap.parse_args()
    setup = fig4.Fig4Setup.quick() if args.quick else fig4.Fig4Setup()
    res = fig4.fig4_sweep(setup)
    reading = setup.reading()
    for key in ("R_e", "R", "k", "not_in_paper", "force", "statistics"):
        print(f"{key}: {reading[key]}")
    summary = res.summary()
    paper = summary["paper"]
    print(f"\n{'':<44}{'proximal':>10}{'medial':>10}{'distal':>10}")
    rows = [
        ("largest mean error, M = 0 (paper 0.6/0.8/1.0)", "largest_mean_error_M_0"),
        ("worst case |gamma| <= 0.3, M = 0 (paper < 0.5)", "worst_case_abs_gamma_le_0.3_M_0"),
        ("worst case |gamma| <= 0.3, all M", "worst_case_abs_gamma_le_0.3_all_M"),
        ("error at gamma = 0, M = 0 (paper 0)", "max_error_at_gamma_0_M_0"),
        ("cases on a joint stop (excluded)", "excluded_at_stop"),
    ]
    for label, key in rows:
        vals = [summary["ours"][n][key] for n in fig4.PHALANX_NAMES]
        print(f"{label:<44}" + "".join(f"{v:>10.3g}" for v in vals))
    print(f"(paper: {paper['largest_mean_error']})")
    for path in fig4.write_fig4(res, args.out):
        print("wrote", path)


if __name__ == "__main__":
    main()
