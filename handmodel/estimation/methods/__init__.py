"""Estimation methods, one module each; see :mod:`handmodel.estimation.registry`."""
