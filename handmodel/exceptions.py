"""Exceptions raised by handmodel.

Every error the library raises on bad input derives from :class:`HandModelError`, so a
caller can catch one type. Each subclass carries the offending item as attributes and a
message that names it and, where there is a finite set of valid choices, lists them.
"""

from __future__ import annotations

from collections.abc import Iterable


def _listing(items: Iterable[str], limit: int = 12) -> str:
    items = list(items)
    shown = ", ".join(repr(s) for s in items[:limit])
    if len(items) > limit:
        shown += f", ... ({len(items) - limit} more)"
    return shown or "(none)"


class HandModelError(Exception):
    """Root of every error raised by handmodel."""


class URDFError(HandModelError):
    """A URDF file cannot be read, or does not describe a valid model.

    Attributes:
        path: The file (or ``"<string>"``) that failed.
    """

    def __init__(self, message: str, path: str | None = None) -> None:
        self.path = path
        where = f"{path}: " if path else ""
        super().__init__(f"{where}{message}")


class MeshPathError(URDFError):
    """A mesh path of a URDF points outside the folders the model may read.

    Attributes:
        link: The link whose geometry names the mesh, if known.
        uri: The filename as written in the URDF.
    """

    def __init__(self, message: str, uri: str, link: str | None = None) -> None:
        self.uri = uri
        self.link = link
        super().__init__(message)


class UnknownNameError(HandModelError, KeyError):
    """A joint, link, frame or finger name that does not exist.

    Attributes:
        kind: What was looked up (``"joint"``, ``"link"``, ...).
        name: The name asked for.
        valid: The names that do exist.
    """

    def __init__(self, kind: str, name: str, valid: Iterable[str], hint: str = "") -> None:
        self.kind = kind
        self.name = name
        self.valid = tuple(valid)
        msg = f"unknown {kind} {name!r}; valid {kind}s: {_listing(self.valid)}"
        if hint:
            msg += f". {hint}"
        super().__init__(msg)

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class CouplingError(HandModelError):
    """A joint coupling (``<mimic>`` tag or explicit spec) is inconsistent.

    Attributes:
        joint: The joint whose coupling is at fault, if one is.
    """

    def __init__(self, message: str, joint: str | None = None) -> None:
        self.joint = joint
        super().__init__(message)


class FingerError(HandModelError):
    """The kinematic chain is not a planar serial finger this library can model.

    Attributes:
        joint: The joint at fault, if one is.
        link: The link at fault, if one is.
    """

    def __init__(self, message: str, joint: str | None = None, link: str | None = None) -> None:
        self.joint = joint
        self.link = link
        super().__init__(message)


class PlanarityError(FingerError):
    """The flexion axes of a finger are not all parallel."""


class ContactError(HandModelError):
    """A contact specification is invalid (unknown link, zero direction, ...).

    Attributes:
        link: The link named by the contact.
    """

    def __init__(self, message: str, link: str | None = None) -> None:
        self.link = link
        super().__init__(message)


class InputError(HandModelError, ValueError):
    """An array argument has the wrong shape, or holds NaN or inf.

    Attributes:
        argument: The argument's name.
    """

    def __init__(self, message: str, argument: str | None = None) -> None:
        self.argument = argument
        super().__init__(message)


class OutputError(HandModelError, OSError):
    """An output file cannot be written (a directory, a read-only folder, ...).

    Attributes:
        path: The destination that could not be written.
    """

    def __init__(self, message: str, path: str | None = None) -> None:
        self.path = path
        super().__init__(message)

    def __str__(self) -> str:  # OSError would otherwise format its own arguments
        return str(self.args[0])


class ParameterError(HandModelError, ValueError):
    """A model parameter (stiffness, moment arm, ...) is out of its valid range."""


class SolverError(HandModelError):
    """A numerical solve failed in a way that cannot be reported per sample."""


class CalibrationError(HandModelError):
    """Elastic parameters cannot be identified from the given data."""


class LogFormatError(HandModelError):
    """A log file does not follow the documented format.

    Attributes:
        path: The file.
        column: The column at fault, if one is.
        row: The 1-based data row at fault, if one is.
    """

    def __init__(
        self,
        message: str,
        path: str | None = None,
        column: str | None = None,
        row: int | None = None,
    ) -> None:
        self.path = path
        self.column = column
        self.row = row
        where = [p for p in (path, f"column {column!r}" if column else None) if p]
        if row is not None:
            where.append(f"row {row}")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(prefix + message)


class ModelFileError(HandModelError):
    """A model file (TOML) is missing a key or holds an invalid value."""


class ViewerError(HandModelError):
    """The browser viewer cannot start (port busy, ...) or was used after closing."""


class OptionalDependencyError(HandModelError, ImportError):
    """A feature needs an optional extra that is not installed.

    Attributes:
        package: The missing package.
        extra: The ``handmodel[extra]`` that installs it.
    """

    def __init__(self, package: str, extra: str, feature: str) -> None:
        self.package = package
        self.extra = extra
        super().__init__(
            f"{feature} needs the package {package!r}; install it with "
            f"pip install 'handmodel[{extra}]'"
        )


class HandModelWarning(UserWarning):
    """Root of every warning handmodel issues: the input is used, under a documented
    rule, but something in it is suspect."""


class CompileNotice(HandModelWarning):
    """Information, not a problem: numba is compiling handmodel's kernels for this
    machine, which takes 20 to 90 s once; the result is cached on disk, so later runs
    start at once. Silence it with
    ``warnings.filterwarnings("ignore", category=CompileNotice)``."""


class LimitsWarning(HandModelWarning):
    """A file's joint limits contradict its own couplings; the contradicting limits are
    ignored (see :func:`handmodel.model.finger.Finger`'s ``lower``/``upper``).

    Attributes:
        joint: The follower whose limits are ignored.
        master: The coordinate (master joint) they contradict.
    """

    def __init__(self, message: str, joint: str | None = None, master: str | None = None):
        self.joint = joint
        self.master = master
        super().__init__(message)
