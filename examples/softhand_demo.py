"""Estimate the contact forces on the bundled SoftHand finger under a known load.

Run: ``python examples/softhand_demo.py`` (or ``make demo``). Ends by writing the
browser view of the result to ``out/softhand_demo.html`` (opens offline).
"""

from handmodel.paper.demo import run
from handmodel.viz import demo_page


def main() -> None:
    result = run()
    print(result.table())
    page, url = demo_page(result, "out/softhand_demo.html")
    print(f"\nbrowser view written to {page} (self-contained, opens offline)")
    print(f"live view was served at {url} (127.0.0.1 only) and stopped on exit")


if __name__ == "__main__":
    main()
