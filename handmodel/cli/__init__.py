"""The ``handmodel`` command line: one module per command.

Each command module exposes ``register(subparsers)``, which adds its sub-command with a
``func(args) -> int`` default; this package only collects them, importing each command's
heavy dependencies only when it runs.

Exit codes: 0 success; 2 bad input (arguments, files, models: one line ``handmodel CMD:
error: ...`` naming the culprit, no traceback); 1 a failure at run time on valid input
(a numerical solve that cannot proceed).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from ..exceptions import HandModelError, SolverError

#: Exit code for bad input (as argparse uses for bad arguments).
EXIT_INPUT = 2
#: Exit code for a failure at run time on valid input.
EXIT_RUNTIME = 1


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: ``PROG: error: ... (see --help)``."""

    def error(self, message: str):
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


#: Modules that contribute sub-commands, in the order ``--help`` lists them.
COMMAND_MODULES = (
    "handmodel.cli.demo",
    "handmodel.cli.reproduce",
    "handmodel.cli.calibrate",
    "handmodel.cli.estimate",
    "handmodel.cli.info",
    "handmodel.cli.view",
    "handmodel.cli.plot",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered sub-command."""
    parser = _Parser(
        prog="handmodel",
        description="Contact forces on under-actuated robot hands from posture and motor effort.",
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"handmodel {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as ``handmodel: warning (Category): message`` on stderr, one line."""
    text = " ".join(str(message).split())
    print(f"handmodel: warning ({category.__name__}): {text}", file=file or sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the process exit code (see the module docstring)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():  # the library's warnings as one line each
            warnings.showwarning = _show_warning
            return int(args.func(args) or 0)
    except HandModelError as e:
        message = " ".join(str(e).split())  # one line, whatever the message holds
        print(f"handmodel {args.command}: error: {message}", file=sys.stderr)
        return EXIT_RUNTIME if isinstance(e, SolverError) else EXIT_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
