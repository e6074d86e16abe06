"""The ``handmodel`` command line: one module per command.

Each command module exposes ``register(subparsers)``, which adds its sub-command with a
``func(args) -> int`` default; this package only collects them, importing each command's
heavy dependencies only when it runs.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..exceptions import HandModelError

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
    parser = argparse.ArgumentParser(
        prog="handmodel",
        description="Contact forces on under-actuated robot hands from posture and motor effort.",
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"handmodel {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except HandModelError as e:
        print(f"handmodel {args.command}: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
