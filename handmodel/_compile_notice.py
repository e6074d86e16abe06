"""Private: tell the user once when numba compiles handmodel's kernels.

The compiled kernels (``pip install 'handmodel[fast]'``) are compiled on their first
call on a machine, which takes 20 to 90 s, and cached on disk afterwards. :func:`install`
registers a listener on numba's ``numba:compile`` event, which numba fires only when it
really compiles (not when it loads a function from its cache): on the first compilation
of a handmodel function in the process it issues one
:class:`~handmodel.exceptions.CompileNotice` (the command line prints it as one line on
stderr), and nothing on runs whose kernels are cached. Estimators call :func:`install`
when they will run compiled kernels; it does nothing without numba.
"""

from __future__ import annotations

import sys
import threading
import warnings
from types import FrameType

from .exceptions import CompileNotice

#: The notice's text.
MESSAGE = (
    "compiling handmodel's numba kernels (first run only, cached afterwards; this takes "
    "20 to 90 s)..."
)

#: Modules whose frames are not the user's call (numba compiles through contextlib).
_INSIDE = ("numba", "handmodel", "llvmlite", "contextlib", "functools", "threading")
_lock = threading.Lock()
_state = {"installed": False, "told": False}


def _caller() -> tuple[str, int]:
    """File and line of the first frame outside numba and handmodel (the user's call)."""
    frame: FrameType | None = sys._getframe(1)
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if not name.startswith(_INSIDE):
            return frame.f_code.co_filename, frame.f_lineno
        frame = frame.f_back
    return "<handmodel>", 0


def _tell(event) -> None:
    """Issue the notice once, on the first compilation of a handmodel function."""
    data = getattr(event, "data", None) or {}
    dispatcher = data.get("dispatcher") if isinstance(data, dict) else None
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
    if not module.startswith("handmodel"):
        return
    with _lock:
        if _state["told"]:
            return
        _state["told"] = True
    filename, lineno = _caller()
    warnings.warn_explicit(CompileNotice(MESSAGE), CompileNotice, filename, lineno)


def install(import_numba: bool = False) -> None:
    """Register the listener once.

    Args:
        import_numba: Import numba to register it (for a caller about to use the
            compiled kernels); else only if numba is already imported (nothing to
            tell otherwise). Without numba installed, nothing happens.
    """
    if _state["installed"] or ("numba" not in sys.modules and not import_numba):
        return
    with _lock:
        if _state["installed"]:
            return
        try:
            from numba.core import event
        except Exception:
            return

        class _Listener(event.Listener):
            def on_start(self, event):
                _tell(event)

            def on_end(self, event):
                pass

        event.register("numba:compile", _Listener())
        _state["installed"] = True


def installed() -> bool:
    """Whether the listener is registered."""
    return _state["installed"]
