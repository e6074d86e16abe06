"""Watch the bundled SoftHand finger close on an object, forces and all, in the browser.

The tendon force ramps from half to full load while known contact forces (0.5 N
proximal, 0.3 N distal at full load) grow with it; at each step the finger settles, the
paper's estimator recovers the forces from the posture and tendon force, and the viewer
shows the estimate (warm colours) beside the truth (blue). The sweep is sent live, then
saved as an animation with its timeline in one self-contained page.

    .venv/bin/python examples/view_forces.py [--out out] [--hold 30] [--steps 40]

Open the printed URL while it runs (``--hold`` keeps the server up that many seconds);
the page written to ``--out`` opens offline.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import handmodel as hm
from handmodel.designs import softhand
from handmodel.paper import demo
from handmodel.viz import ForceViewer


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out", help="folder for the page")
    p.add_argument("--hold", type=float, default=0.0, help="seconds to keep serving")
    p.add_argument("--steps", type=int, default=40)
    a = p.parse_args(argv)

    params = softhand.DEFAULTS
    finger = softhand.finger()
    elastic = params.ligament()
    est = hm.ContactEstimator(finger, elastic, params.r)
    ramp = np.linspace(0.5, 1.0, a.steps)  # below half load the finger rests on its stops
    qs, truth, estimates = [], [], []
    q = None
    for s in ramp:
        true = s * np.array(demo.TRUE_FORCES)
        q = demo.equilibrium(
            finger, elastic, params.r, s * demo.TENDON_FORCE, true, demo.GRAVITY, q
        )
        qs.append(q)
        truth.append(true)
        estimates.append(est.estimate(q, s * demo.TENDON_FORCE, g=demo.GRAVITY))
    qs, truth = np.array(qs), np.array(truth)
    forces = np.array([e.forces for e in estimates])

    style = hm.viz.ArrowStyle(max_force=float(truth.max()))
    with ForceViewer(finger, style=style) as viewer:
        print(f"live view: {viewer.url}", flush=True)
        for q, e, t in zip(qs, estimates, truth):
            viewer.show(q, e, true_forces=t)  # drawn at the estimate's own contact points
            time.sleep(1 / 60)
        viewer.animate(qs, forces, dt=0.05, true_forces=truth)
        page = viewer.save_html(Path(a.out) / "view_forces.html")
        print(f"wrote {page} ({len(qs)} frames, 0.05 s apart)")
        time.sleep(max(0.0, a.hold))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
