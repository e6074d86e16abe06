"""Model files: what a URDF cannot say about a finger or a hand, in TOML.

* :mod:`handmodel.modelfile.schema`: :class:`ModelFile` and :class:`HandTable`, their
  validation and :func:`loads` / :func:`load`;
* :mod:`handmodel.modelfile.toml`: reading and writing the TOML itself, atomically.
"""

from .schema import (
    ELASTIC_TYPES,
    HandTable,
    ModelFile,
    elastic_field,
    elastic_table,
    load,
    load_params,
    loads,
    save_params,
)
from .toml import toml_dumps, write_text_atomic

__all__ = [
    "ELASTIC_TYPES",
    "HandTable",
    "ModelFile",
    "elastic_field",
    "elastic_table",
    "load",
    "load_params",
    "loads",
    "save_params",
    "toml_dumps",
    "write_text_atomic",
]
