"""The bundled SoftHand finger under a known contact load: truth beside estimates.

A known normal force acts at the midpoint of each phalanx (hypotheses H1*, H2*); the
tendon pulls with a known force; the finger settles where the tendon, the ligaments,
gravity and the contacts balance. From that posture and the tendon force alone, each
estimator recovers the contact forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..designs import softhand
from ..estimation.estimator import ContactEstimator, Estimate
from ..model.finger import Finger
from ..sim.quasistatic import equilibrium

#: The demo's tendon force [N].
TENDON_FORCE = 8.0
#: The demo's true normal force per phalanx [N] (on the object, at the midpoints).
TRUE_FORCES = (0.5, 0.0, 0.3)
#: Gravity in the base frame [m/s^2]: palm up.
GRAVITY = (0.0, 0.0, -9.81)


@dataclass(frozen=True)
class DemoResult:
    """What the demo computed.

    Attributes:
        finger: The bundled SoftHand finger.
        q: (n,) equilibrium posture [rad] (half angles).
        f: Tendon force [N].
        true_forces: (m,) the applied normal forces [N].
        estimates: ``{method: Estimate}``.
    """

    finger: Finger
    q: np.ndarray
    f: float
    true_forces: np.ndarray
    estimates: dict[str, Estimate]

    def table(self) -> str:
        """A plain-text table: per phalanx, the true force and each estimate [N]."""
        methods = list(self.estimates)
        head = f"{'phalanx':<32}{'true [N]':>10}" + "".join(f"{m + ' [N]':>12}" for m in methods)
        lines = [
            "Bundled SoftHand finger, tendon force "
            f"{self.f:.2f} N, gravity {GRAVITY} m/s^2 (palm up)",
            "posture, relative joint angles [deg]: "
            + ", ".join(f"{v:.2f}" for v in np.degrees(self.finger.relative_angles(self.q))),
            head,
            "-" * len(head),
        ]
        for j, name in enumerate(self.finger.phalanges):
            row = f"{name:<32}{self.true_forces[j]:>10.4f}"
            row += "".join(f"{self.estimates[m].forces[j]:>12.4f}" for m in methods)
            lines.append(row)
        lines.append("-" * len(head))
        lines.append(
            f"{'torque residual [N m]':<42}"
            + "".join(f"{self.estimates[m].residual_norm:>12.2e}" for m in methods)
        )
        lines.append(
            f"{'valid sample':<42}"
            + "".join(f"{bool(self.estimates[m].valid)!s:>12}" for m in methods)
        )
        return "\n".join(lines)


def run(seed: int = 0) -> DemoResult:
    """Run the demo. ``seed`` perturbs the true forces (0: the documented load)."""
    params = softhand.DEFAULTS
    finger = softhand.finger()
    true = np.array(TRUE_FORCES, float)
    if seed:
        true = true * np.random.default_rng(seed).uniform(0.5, 1.5, true.shape)
    elastic = params.ligament()
    q = equilibrium(finger, elastic, params.r, TENDON_FORCE, true, GRAVITY)
    estimates = {}
    for method in ("paper", "nnls", "pinv"):
        est = ContactEstimator(finger, elastic=elastic, transmission=params.r, method=method)
        estimates[method] = est.estimate(q, TENDON_FORCE, g=GRAVITY)
    return DemoResult(finger, q, TENDON_FORCE, true, estimates)
