"""The demo of `make demo`: a known load on the bundled finger, estimated back."""

from __future__ import annotations

import numpy as np

from handmodel.cli import main
from handmodel.designs import softhand
from handmodel.paper.demo import GRAVITY, TENDON_FORCE, TRUE_FORCES, run


def test_demo_recovers_the_known_load():
    result = run()
    truth = np.array(TRUE_FORCES)
    # the posture really is an equilibrium of the applied load
    p = softhand.DEFAULTS
    balance = (
        np.asarray(p.r) * TENDON_FORCE
        - p.ligament().torque(result.q)
        - result.finger.gravity(result.q, GRAVITY)
        - result.finger.reduced_jacobian(result.q) @ truth
    )
    assert np.max(np.abs(balance)) < 1e-12
    assert result.finger.within_limits(result.q)
    for method in ("paper", "nnls"):
        np.testing.assert_allclose(result.estimates[method].forces, truth, atol=1e-9)
    assert np.linalg.norm(result.estimates["pinv"].forces - truth) > 0.1


def test_demo_command_prints_the_table(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "true [N]" in out and "paper [N]" in out
    assert "softhand_finger_distal_link" in out
