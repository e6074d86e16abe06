"""Hand-level estimation over shared coordinates: SharedHandEstimator build and solve.

On the one-motor test gripper (``tests/data/one_motor_gripper.urdf``: two fingers, four
phalanges, one coordinate) and, where ``../shared`` is present, the Robotiq 2F-85 (four
chains, six phalanges). ``build`` stacks the fingers' contact maps and evaluates gravity
with Pinocchio one sample at a time; ``solve`` without a hypothesis bounds every force
by two linear programmes per phalanx and sample (the force range); with the grasp
hypothesis the system is determined and only the non-negative least squares runs.
Times are from one run of this script on a shared machine; compare them to each other.

    .venv/bin/python benchmarks/bench_shared.py [--samples 200] [--repeat 3]
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from _timing import best

import handmodel as hm

ROOT = Path(__file__).resolve().parents[1]
GRIPPER = ROOT / "tests" / "data" / "one_motor_gripper.urdf"
ROBOTIQ = ROOT.parent / "shared" / "hands" / "third_party" / "robotiq_2f85"


def cases():
    """``(label, hand, hypothesis)`` for each hand found."""
    grip = hm.Hand.from_urdf(GRIPPER)
    yield "one-motor gripper", grip, hm.GraspHypothesis()
    urdf = ROBOTIQ / "robotiq_arg2f_85.urdf"
    if urdf.is_file():
        pad = ((0, -0.0220203, 0.03242), (0, -1, 0))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hm.exceptions.LimitsWarning)
            hand = hm.Hand.from_urdf(
                urdf,
                package_dirs=[str(ROBOTIQ)],
                contacts={
                    "finger0": {"left_inner_finger": pad},
                    "right": {"right_inner_finger": pad},
                },
            )
        pads = {"finger0": "left_inner_finger", "right": "right_inner_finger"}
        yield "Robotiq 2F-85", hand, hm.GraspHypothesis(pads=pads)


def rows(label: str, hand, hyp, samples: int, repeat: int, rng) -> list[str]:
    """One table row per step for one hand."""
    est = hm.SharedHandEstimator(hand, transmission=np.ones(hand.n))
    q = rng.uniform(0.1, 0.7, (samples, hand.n))
    f = rng.uniform(0.05, 0.5, samples)
    g = (0.0, 0.0, -9.81)
    problem = est.build(q, f, g)
    steps = {
        "build (stack + gravity)": lambda: est.build(q, f, g),
        "solve, force ranges": lambda: est.solve(problem, None),
        "solve, grasp hypothesis": lambda: est.solve(problem, hyp),
    }
    out = []
    for step, fn in steps.items():
        cpu, wall = best(fn, repeat)
        scale = 1e6 / samples
        out.append(f"{label:<20} {step:<28} {wall * scale:>10.1f} {cpu * scale:>10.1f}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{args.samples} samples, best of {args.repeat}; us per sample")
    print(f"{'hand':<20} {'step':<28} {'wall':>10} {'CPU':>10}")
    print("-" * 70)
    for label, hand, hyp in cases():
        print("\n".join(rows(label, hand, hyp, args.samples, args.repeat, rng)))
    print(f"\nrerun: .venv/bin/python benchmarks/bench_shared.py --samples {args.samples}")


if __name__ == "__main__":
    main()
