"""The shipped ``auto`` prior of the OpenHand-style pin-joint finger: fitted on its own
simulated grasps, and picked by ``prior_for`` for ``urdf/openhand_finger.urdf``."""

from __future__ import annotations

import warnings

import numpy as np

import handmodel as hm
from handmodel._data import bundled
from handmodel.estimation.methods.auto import prior_for
from handmodel.estimation.prior import BUNDLED_PRIORS, bundled_prior
from handmodel.exceptions import HandModelWarning


def test_the_openhand_finger_gets_its_own_shipped_prior():
    assert BUNDLED_PRIORS["openhand"] == "auto_prior_openhand.json"
    assert bundled(BUNDLED_PRIORS["openhand"]).is_file()
    mf = hm.modelfile.load(bundled("openhand_finger.toml"))
    finger = mf.finger()
    with warnings.catch_warnings():
        warnings.simplefilter("error", HandModelWarning)  # no "no shipped prior"
        prior = prior_for(finger)
    assert prior.source == bundled_prior("openhand").source
    assert prior.phalanges == 2 and "simulated" in prior.source
    np.testing.assert_allclose(prior.lengths, finger.phalanx_lengths)
    # the SoftHand fingers keep theirs
    from handmodel.designs import softhand

    assert prior_for(softhand.finger()).source == bundled_prior("softhand").source


def test_auto_runs_on_the_openhand_finger_with_its_prior():
    """A posture the springs and the tendon alone explain (no contact): ``auto`` finds
    no contact on either phalanx."""
    mf = hm.modelfile.load(bundled("openhand_finger.toml"))
    finger = mf.finger()
    field, r = mf.elastic(), np.asarray(mf.r)
    f = 6.0
    q = np.array([-0.2, -0.1]) + r * f / np.array([0.12, 0.08])  # r f = k (q - q0)
    est = hm.ContactEstimator(finger, field, r, method="auto")
    res = est.estimate(q[None], np.array([f]), np.zeros((1, 3)))
    assert np.all(res.details.probability < 0.5)
    assert np.all(res.forces < 0.3)
