"""The physics terms of the balance ``J_r^T lambda = r f - E(q) - G(q)``.

* :mod:`~handmodel.terms.elastic`: the elastic field ``E(q)`` (SoftHand ligaments,
  linear springs, any custom field) [N m];
* :mod:`~handmodel.terms.transmission`: the tendon's moment arms ``r`` [m], the motor
  constant, and a whole hand's transmission.

Gravity ``G(q)`` comes from the model (:meth:`handmodel.Finger.gravity`).
"""

from .elastic import CustomField, ElasticField, LinearSpring, SoftHandLigament
from .transmission import HandTransmission, Motor, Transmission

__all__ = [
    "CustomField",
    "ElasticField",
    "HandTransmission",
    "LinearSpring",
    "Motor",
    "SoftHandLigament",
    "Transmission",
]
