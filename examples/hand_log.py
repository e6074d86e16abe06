"""A synthetic log of the bundled five-finger hand with known contact forces.

Each sample's posture is every finger's quasi-static equilibrium under the tendon force
and known normal forces at the phalanx midpoints (H1*, H2*); the log holds the tendon
force and every phalanx's relative angle, numbered across the hand (``theta1..theta14``),
and the true forces beside them (``truth1..``). ``handmodel estimate`` recovers them.

Run::

    .venv/bin/python examples/hand_log.py --out /tmp/hand   # writes /tmp/hand/hand.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from handmodel import modelfile
from handmodel.designs import softhand_hand
from handmodel.sensing import logs
from handmodel.sim.quasistatic import equilibrium


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="folder for hand.csv")
    parser.add_argument("--samples", type=int, default=5)
    args = parser.parse_args(argv)
    model = modelfile.load(softhand_hand.BUNDLED_MODEL)
    est = model.hand_estimator()
    g = np.asarray(model.gravity, float)
    rng = np.random.default_rng(0)
    T = args.samples
    f = np.linspace(7.0, 8.0, T)  # tendon force [N]
    fingers = list(est.hand.fingers.items())
    m = sum(fi.m for _, fi in fingers)
    lam = rng.uniform(0.05, 0.25, (T, m))  # true normal forces [N]
    theta = np.zeros((T, m))
    j = 0
    for k, fi in fingers:
        e = est.estimators[k]
        for s in range(T):
            q = equilibrium(fi, e.elastic, e.transmission, f[s], lam[s, j : j + fi.m], g)
            theta[s, j : j + fi.m] = fi.relative_angles(q)
        j += fi.m
    truth = {f"truth{i + 1}": lam[:, i] for i in range(m)}
    units = {name: "N" for name in truth}
    log = logs.Log(time=np.arange(T) * 0.01, force=f, theta=theta, extra=truth, extra_units=units)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = logs.write_log(out / "hand.csv", log)
    print(f"wrote {path}: {T} samples, {m} phalanges")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
