"""Core sub-commands: ``demo``."""

from __future__ import annotations


def register(sub) -> None:
    """Add the core sub-commands to ``sub``."""
    p = sub.add_parser(
        "demo", help="estimate forces on the bundled SoftHand finger under a known load"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the contact load")
    p.set_defaults(func=_demo)


def _demo(args) -> int:
    from ..paper.demo import run

    print(run(seed=args.seed).table())
    return 0
