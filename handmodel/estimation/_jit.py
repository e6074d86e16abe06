"""Private: the compilation options shared by the compiled (numba) kernels."""

from __future__ import annotations

#: Compilation options of the compiled kernels: ``fastmath`` only where results move
#: by an ulp (fused multiply-adds, reciprocals): no flag that assumes finite values or
#: ignores the sign of zero, which the flags use.
JIT: dict = {
    "cache": True,
    "error_model": "numpy",
    "nogil": True,
    "boundscheck": False,
    "fastmath": {"contract", "arcp"},
}
