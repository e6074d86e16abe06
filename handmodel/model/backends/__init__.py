"""Kinematics backends: how a finger's contact frames, Jacobian and gravity are evaluated.

* :mod:`~handmodel.model.backends.planar`: a planar chain compiled once into
  trigonometric features, vectorised over samples;
* Pinocchio, one sample at a time, the reference every compiled chain is checked
  against.
"""
