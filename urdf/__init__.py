"""The bundled descriptions, shipped as the package data ``handmodel.data``.

This folder holds URDFs and model files only; see :mod:`handmodel._data`.
"""
