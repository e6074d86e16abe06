"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import handmodel as hm

ROOT = Path(__file__).resolve().parent.parent
#: Published SoftHand URDFs, beside the checkout (see the README's "Bring your own hand").
HANDS = ROOT.parent / "shared" / "hands"


def requires_hands():
    """Skip a test where the published hand descriptions are absent."""
    return pytest.mark.skipif(
        not HANDS.is_dir(), reason=f"published hand URDFs not found at {HANDS}"
    )


@pytest.fixture(scope="session")
def softhand_finger() -> hm.Finger:
    """The bundled SoftHand finger, loaded from urdf/ as a user would."""
    return hm.Finger.from_urdf(ROOT / "urdf" / "softhand_finger.urdf")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
