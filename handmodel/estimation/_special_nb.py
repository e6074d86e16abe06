"""Private: SciPy's normal-distribution special functions, callable from numba kernels.

The compiled posterior (:mod:`handmodel.estimation._posterior_kernel`) calls the very
functions the NumPy path calls (``scipy.special.ndtr``, ``log_ndtr``, ``ndtri`` and
``owens_t``), bound through ``scipy.special.cython_special``'s C entry points, so the
two paths agree to round-off. Imports numba.
"""

from __future__ import annotations

import llvmlite.binding as llvm  # type: ignore[import-untyped]
import numba as nb
from numba.extending import get_cython_function_address

__all__ = ["log_ndtr", "ndtr", "ndtri", "owens_t"]

_MODULE = "scipy.special.cython_special"
_F8 = nb.float64


def _bind(name: str, nargs: int, check: str):
    """An external function of numba's linker, by a stable symbol name (so that the
    kernels calling it can be cached on disk), after checking through ctypes that the
    entry point is SciPy's ``check`` on doubles (not another specialisation).

    Raises:
        ImportError: SciPy has no such entry point or it computes something else
            (the callers then use the NumPy path).
    """
    import ctypes

    import scipy.special as sp

    try:
        address = get_cython_function_address(_MODULE, name)
    except (ValueError, AttributeError) as e:
        raise ImportError(f"scipy.special has no C entry point {name}: {e}") from e
    args = (0.3, 0.7)[:nargs]
    value = ctypes.CFUNCTYPE(ctypes.c_double, *([ctypes.c_double] * nargs))(address)(*args)
    if value != float(getattr(sp, check)(*args)):
        raise ImportError(f"scipy.special's {name} is not {check} on doubles")
    symbol = f"handmodel_scipy_{name}"
    llvm.add_symbol(symbol, address)
    return nb.types.ExternalFunction(symbol, _F8(*([_F8] * nargs)))


_ndtr = _bind("__pyx_fuse_1ndtr", 1, "ndtr")  # the double (not complex) specialisation
_log_ndtr = _bind("__pyx_fuse_1log_ndtr", 1, "log_ndtr")
_ndtri = _bind("ndtri", 1, "ndtri")
_owens_t = _bind("owens_t", 2, "owens_t")


@nb.njit(cache=True, nogil=True)
def ndtr(x):
    """``P(Z <= x)``, ``Z`` standard normal (``scipy.special.ndtr``)."""
    return _ndtr(x)


@nb.njit(cache=True, nogil=True)
def log_ndtr(x):
    """``log P(Z <= x)`` (``scipy.special.log_ndtr``, accurate deep in the tails)."""
    return _log_ndtr(x)


@nb.njit(cache=True, nogil=True)
def ndtri(p):
    """The standard normal quantile of ``p`` (``scipy.special.ndtri``)."""
    return _ndtri(p)


@nb.njit(cache=True, nogil=True)
def owens_t(h, a):
    """Owen's T function ``T(h, a)`` (``scipy.special.owens_t``)."""
    return _owens_t(h, a)
