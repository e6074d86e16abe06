"""From sensor logs to contact forces, end to end, on synthetic logs with a known truth.

1. A free-closure log of the bundled SoftHand finger (no contact): IMUs on the base and
   on every phalanx, motor current; the ligaments are the paper's identified ones.
2. ``handmodel calibrate`` identifies k and P from it.
3. A grasp log: the tendon closes the finger, then an object pushes back on the
   phalanges with known normal forces (the postures solve the quasi-static balance).
4. ``handmodel estimate --method paper`` turns the grasp log into forces (its forces
   satisfy the paper's hypotheses, where that estimator is exact); the script
   compares them with the truth.

Run from anywhere::

    .venv/bin/python examples/log_to_forces.py --out /tmp/handmodel_logs
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import handmodel as hm
from handmodel import cli, modelfile
from handmodel._data import bundled
from handmodel.sensing import logs, synthetic

MODEL = bundled("softhand_finger.toml")  # shipped with the package
NOISE = {"acc_noise": 0.02, "gyr_noise": 0.002, "gyr_bias": 0.002}  # [m/s^2], [rad/s]
RATE = 200.0  # [Hz]
CURRENT_NOISE = 0.002  # [A]


def make_logs(out: Path, seed: int = 0) -> dict:
    model = modelfile.load(MODEL)
    finger = model.finger()
    elastic, r, motor = model.elastic(), model.transmission(), model.motor()
    g = model.gravity
    rng = np.random.default_rng(seed)

    # 1. free closure: tendon force 1.2 N -> 8 N and back over 6 s
    t = np.arange(0.0, 6.0, 1 / RATE)
    f = 1.2 + 6.8 * np.sin(np.pi * t / 6.0) ** 2
    q = synthetic.free_closure(finger, elastic, r, f, g)
    log = synthetic.synthetic_log(
        finger, t, q, f, g, motor=motor, current_noise=CURRENT_NOISE, rng=rng, **NOISE
    )
    logs.write_log(out / "free_closure.csv", log, {"truth": "k, P of urdf/softhand_finger.toml"})

    # 3. grasp: close to 8 N, then contact forces ramp up to (0.4, 0.25, 0.15) N
    t = np.arange(0.0, 3.0, 1 / RATE)
    f = np.minimum(1.2 + 6.8 * t / 1.0, 8.0)
    ramp = np.clip((t - 1.5) / 1.0, 0.0, 1.0)
    ramp = ramp * ramp * (3 - 2 * ramp)  # smooth step
    lam = ramp[:, None] * np.array([0.4, 0.25, 0.15])
    q = synthetic.loaded_trajectory(finger, elastic, r, f, lam, g)
    truth = {f"truth{j + 1}": (lam[:, j], "N") for j in range(finger.m)}
    log = synthetic.synthetic_log(
        finger, t, q, f, g, motor=motor, current_noise=CURRENT_NOISE, rng=rng, extra=truth, **NOISE
    )
    logs.write_log(out / "grasp.csv", log)
    return {"truth_lambda": lam}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="folder for the logs and results")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    make_logs(out, args.seed)
    params = out / "params.toml"
    forces = out / "forces.csv"
    rc = cli.main(
        ["calibrate", "--model", str(MODEL), "--log", str(out / "free_closure.csv"),
         "--out", str(params), "--plot", str(out / "fig9.png")]
    )  # fmt: skip
    if rc:
        return rc
    true_k = np.array(hm.softhand.DEFAULTS.k)
    fitted = modelfile.load_params(params)["elastic"]
    print("true k [N/m]", true_k, " fitted", np.round(fitted["k"], 2))
    print("true P [-]  ", np.array(hm.softhand.DEFAULTS.P), " fitted", np.round(fitted["P"], 4))
    # the log's forces are normal and at the paper's points (H1*, H2*): the paper's
    # estimator, exact there, instead of the default on logs ("auto")
    rc = cli.main(
        ["estimate", "--model", str(MODEL), "--params", str(params),
         "--log", str(out / "grasp.csv"), "--out", str(forces), "--method", "paper"]
    )  # fmt: skip
    if rc:
        return rc
    est = logs.read_table(forces)
    truth = logs.read_table(out / "grasp.csv")
    m = 3
    lam = np.column_stack([est.column(f"lambda{j + 1}") for j in range(m)])
    ref = np.column_stack([truth.column(f"truth{j + 1}") for j in range(m)])
    err = np.abs(lam - ref)
    # the first 0.5 s: the finger is still near its joint limits, where the ligament's
    # tanh(ks q) factor makes the force very sensitive to the posture
    late = est.column("time") >= 0.5
    print("estimated vs true contact forces, grasp log:")
    print("  max |error| per phalanx [N]:", np.round(err.max(axis=0), 4))
    print("  after 0.5 s, max |error| [N]:", np.round(err[late].max(axis=0), 4))
    print("  rms error per phalanx [N]:  ", np.round(np.sqrt((err**2).mean(axis=0)), 4))
    last = slice(-int(RATE * 0.5), None)
    print("  mean estimate, last 0.5 s [N]:", np.round(lam[last].mean(axis=0), 4))
    print("  truth, last 0.5 s [N]:        ", np.round(ref[last].mean(axis=0), 4))
    print(f"results in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
