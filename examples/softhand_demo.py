"""Estimate the contact forces on the bundled SoftHand finger under a known load.

Run: ``python examples/softhand_demo.py`` (or ``make demo``).
"""

from handmodel.demo import run


def main() -> None:
    result = run()
    print(result.table())


if __name__ == "__main__":
    main()
