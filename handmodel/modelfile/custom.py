"""The ``[elastic]`` table of a user's elastic field (:class:`~handmodel.CustomField`).

Form (a model or parameters file)::

    [elastic]
    type = "custom"
    callable = "mypackage.springs:cubic"    # module:function, imported on loading
    n = 3                                   # coordinates the field is defined for
    # jacobian = "mypackage.springs:cubic_stiffness"   # optional, else central
    # step = 1e-6                                      # differences with this step [rad]

    [elastic.params]                        # optional: what calibration fits
    k = [0.02, 0.02, 0.01]                  # numbers or (nested) lists, in the
    q0 = 0.0                                # units the function expects

The function is called ``function(q, **params)`` with ``q`` of shape (N, n) [rad] and
returns the elastic torques ``E(q)`` (N, n) [N m] on the coordinates, positive opposing
flexion as every field's (:mod:`handmodel.terms.elastic`); a ``jacobian`` function,
``jacobian(q, **params)``, returns (N, n, n) [N m/rad]. The module is found on
``sys.path`` (install it, or set ``PYTHONPATH``); loading the file imports it and so runs
its code: load such files only from sources you trust.

:func:`custom_params` validates the table, :func:`custom_field` imports the functions and
builds the field, :func:`custom_table` writes a field back (its functions must be
importable under their own names: module-level functions, not lambdas or closures).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..exceptions import HandModelError, ModelFileError
from ._checks import known_keys, string

__all__ = ["custom_field", "custom_params", "custom_table", "import_callable"]

#: Keys of a custom ``[elastic]`` table.
CUSTOM_KEYS = ("type", "callable", "n", "jacobian", "step", "params")
_SIGNATURE = "function(q, **params) -> E, q of shape (N, n) [rad], E of shape (N, n) [N m]"


def _path(value, where: str, key: str) -> str:
    text = string(value, f"{where}: [elastic] {key}", "package.module:function")
    module, sep, attr = text.partition(":")
    if (
        not sep
        or not module
        or not attr
        or not all(part.isidentifier() for part in (*module.split("."), *attr.split(".")))
    ):
        raise ModelFileError(
            f"{where}: [elastic] {key} = {text!r} must be 'package.module:function' (a "
            "module on sys.path, a colon, a function defined at its top level)"
        )
    return text


def custom_params(tab: Mapping, where: str) -> dict[str, Any]:
    """A validated custom ``[elastic]`` table: ``callable`` (and ``jacobian``) paths,
    ``n``, ``step`` and ``params`` ``{name: float or tuple}``; nothing imported yet.

    Raises:
        ModelFileError: A missing or unknown key, a path not of the form
            ``module:function``, ``n`` not a positive integer, ``step`` not positive, a
            parameter not a number or a list of numbers.
    """
    known_keys(tab, CUSTOM_KEYS, "elastic", where)
    for key in ("callable", "n"):
        if key not in tab:
            raise ModelFileError(
                f"{where}: [elastic] of type 'custom' is missing {key} (callable = "
                '"package.module:function", n = the number of coordinates)'
            )
    n = tab["n"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ModelFileError(f"{where}: [elastic] n must be an integer >= 1, got {n!r}")
    out: dict[str, Any] = {"type": "custom", "callable": _path(tab["callable"], where, "callable")}
    out["n"] = int(n)
    if "jacobian" in tab:
        out["jacobian"] = _path(tab["jacobian"], where, "jacobian")
    if "step" in tab:
        step = tab["step"]
        if isinstance(step, bool) or not isinstance(step, (int, float)) or not step > 0:
            raise ModelFileError(f"{where}: [elastic] step must be > 0 [rad], got {step!r}")
        out["step"] = float(step)
    if "params" in tab:
        params = tab["params"]
        if not isinstance(params, Mapping) or not params:
            raise ModelFileError(
                f"{where}: [elastic.params] must be a table of parameters (name = number "
                f"or list), got {params!r}"
            )
        out["params"] = {
            str(k): _value(v, f"{where}: [elastic.params] {k}") for k, v in params.items()
        }
    return out


def _value(v, where: str):
    """A parameter: a finite number, or a (nested, rectangular) list of them, made
    immutable (a float or nested tuples)."""

    def numbers(x) -> bool:
        if isinstance(x, (list, tuple)):
            return all(numbers(y) for y in x)
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    if not numbers(v):
        raise ModelFileError(f"{where} must be a number or a list of numbers, got {v!r}")
    try:
        arr = np.asarray(v, dtype=float)
    except ValueError as e:  # ragged lists
        raise ModelFileError(f"{where} must be a rectangular list of numbers ({e})") from e
    if not np.all(np.isfinite(arr)):
        raise ModelFileError(f"{where} must be finite numbers, got {v!r}")
    return float(arr) if arr.ndim == 0 else _frozen(arr.tolist())


def _frozen(x):
    return tuple(_frozen(v) for v in x) if isinstance(x, list) else float(x)


def import_callable(path: str, what: str = "callable") -> Callable[..., Any]:
    """The function ``module:attribute`` names, imported.

    Raises:
        ModelFileError: The module cannot be imported (or fails while importing), it has
            no such attribute, or the attribute is not callable; the message names the
            module, the attribute and the signature the function must have.
    """
    module_name, _, attr = path.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        raise ModelFileError(
            f"[elastic] {what} = {path!r}: module {module_name!r} cannot be imported ({e}); "
            "install it or put its folder on PYTHONPATH"
        ) from e
    except Exception as e:  # the user's module raised while importing
        raise ModelFileError(
            f"[elastic] {what} = {path!r}: importing module {module_name!r} failed: "
            f"{type(e).__name__}: {e}"
        ) from e
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ModelFileError(
                f"[elastic] {what} = {path!r}: module {module_name!r} has no attribute "
                f"{attr!r}; define {_SIGNATURE} there"
            )
        obj = getattr(obj, part)
    if not callable(obj):
        raise ModelFileError(
            f"[elastic] {what} = {path!r} is a {type(obj).__name__}, not a function; it "
            f"must be {_SIGNATURE}"
        )
    return obj


def custom_field(params: Mapping[str, Any]):
    """The :class:`~handmodel.CustomField` of a validated custom table (its functions
    imported).

    Raises:
        ModelFileError: A function cannot be imported, or the field's parameters are
            refused.
    """
    from ..terms.elastic import CustomField

    func = import_callable(params["callable"])
    jac = import_callable(params["jacobian"], "jacobian") if "jacobian" in params else None
    values = params.get("params")
    try:
        return CustomField(
            func,
            int(params["n"]),
            jacobian=jac,
            step=params.get("step", 1e-6),
            params=None if values is None else {k: np.array(v) for k, v in values.items()},
        )
    except HandModelError as e:
        raise ModelFileError(f"[elastic] of type 'custom': {e}") from e


def _name_of(func, what: str) -> str:
    """``module:qualname`` of a function, checked to import back to the same object."""
    module, qual = getattr(func, "__module__", None), getattr(func, "__qualname__", None)
    if not module or not qual or "<" in qual or module == "__main__":
        raise ModelFileError(
            f"the CustomField's {what} {func!r} cannot be written to a model file: it has "
            "no importable name (a lambda, a closure, or defined in __main__); define it "
            "at the top level of a module"
        )
    path = f"{module}:{qual}"
    if import_callable(path, what) is not func:
        raise ModelFileError(
            f"the CustomField's {what} is not the object {path!r} imports; define it at "
            "the top level of its module under that name"
        )
    return path


def custom_table(field) -> dict[str, Any]:
    """The ``[elastic]`` table of a :class:`~handmodel.CustomField` (its parameters'
    current values).

    Raises:
        ModelFileError: A function has no importable name.
    """
    out: dict[str, Any] = {
        "type": "custom",
        "callable": _name_of(field.func, "function"),
        "n": int(field.n),
    }
    if field.jacobian is not None:
        out["jacobian"] = _name_of(field.jacobian, "jacobian")
    if field.step != 1e-6:
        out["step"] = float(field.step)
    if field.params is not None:
        out["params"] = {
            k: float(v) if np.ndim(v) == 0 else _frozen(np.asarray(v, float).tolist())
            for k, v in field.params.items()
        }
    return out
