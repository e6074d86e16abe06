"""How much the comparison's headline ratios move with the random seed.

``handmodel reproduce compare`` draws its quasi-static cases with seed 7. This script
reruns the same comparison (:func:`handmodel.paper.compare.run_comparison`, without the
MuJoCo grasps, which do not depend on the seed) for other seeds and prints, for the
``single_relaxed`` family (one contact anywhere on a phalanx, inclined inside the
cone), the median relative error of ``located`` with each criterion divided by the
paper estimator's, seed by seed, and their range.

Run (several minutes: every estimator on every family, per seed)::

    .venv/bin/python examples/compare_seeds.py --seeds 1 2 3 4 5
"""

from __future__ import annotations

import argparse
import tempfile

from handmodel.paper.compare import run_comparison

#: (label in the comparison, what the README calls it)
CRITERIA = (("located", "default criterion"), ("located_sparse", "fewest contacts"))


def ratios(seed: int, n_cases: int, out) -> dict[str, float]:
    """``{label: located median / paper median}`` on ``single_relaxed`` for one seed."""
    data = run_comparison(out, n_cases=n_cases, seed=seed, grasps=False, verbose=False)
    rows = data["results"]["single_relaxed"]
    paper = rows["paper"]["relative_error_median"]
    return {label: rows[label]["relative_error_median"] / paper for label, _ in CRITERIA}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--cases", type=int, default=300, help="cases drawn per family")
    args = ap.parse_args(argv)
    table = {}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            table[seed] = ratios(seed, args.cases, f"{tmp}/{seed}")
            cells = "  ".join(f"{table[seed][label]:.3f}" for label, _ in CRITERIA)
            print(f"seed {seed:3d}  {cells}", flush=True)
    print("single_relaxed, located median / paper median:")
    for label, name in CRITERIA:
        values = [table[s][label] for s in args.seeds]
        print(f"  {label:15s} ({name}): {min(values):.3f} - {max(values):.3f}")
    print(
        "rerun: .venv/bin/python examples/compare_seeds.py --seeds "
        + " ".join(map(str, args.seeds))
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
