"""Live viewer update rate: ForceViewer.show() per second for the bundled SoftHand finger.

Each show() places every link (Pinocchio forward kinematics), moves every force arrow
and switches its colour step when the force crosses one, and sends each change to the
loopback meshcat server, waiting for its acknowledgement. Three cases: the server alone
(no browser), without a server (the in-process scene record only), and with a headless
Chromium page connected when one is installed (the server then also forwards every
command over the WebSocket). The goal is >= 60 updates per second for one finger.
Rates are from one run of this script on a shared machine; compare them to each other.

    .venv/bin/python benchmarks/bench_viewer.py [--frames 600]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from handmodel.paper import demo
from handmodel.viz import ForceViewer


def rate(viewer: ForceViewer, q0: np.ndarray, f0: np.ndarray, frames: int) -> float:
    """show() calls per second over a closing-and-loading sweep of ``frames`` updates."""
    s = np.linspace(0.3, 1.0, frames)
    qs = s[:, None] * q0
    fs = s[:, None] * f0 * 2.0  # crosses several colour steps
    t0 = time.perf_counter()
    for q, f in zip(qs, fs):
        viewer.show(q, f, true_forces=f0)
    return frames / (time.perf_counter() - t0)


def with_browser(viewer: ForceViewer):
    """A headless Chromium on the live page, or None where there is none."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        return None
    profile = tempfile.mkdtemp(prefix="bench-viewer-")
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--no-first-run",
        "--disable-background-networking",
        f"--user-data-dir={profile}",
        "--remote-debugging-port=0",  # keeps the page open until we stop it
        viewer.url,
    ]
    proc = subprocess.Popen([exe, *flags], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        if viewer.browsers() > 0:
            return proc
        time.sleep(0.1)
    proc.terminate()
    proc.wait(10)
    return None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=600)
    a = p.parse_args(argv)
    r = demo.run()
    rows = []
    with ForceViewer(r.finger, serve=False) as v:
        rows.append(("no server (scene record only)", rate(v, r.q, r.true_forces, a.frames)))
    with ForceViewer(r.finger) as v:
        rows.append(("loopback server, no browser", rate(v, r.q, r.true_forces, a.frames)))
        browser = with_browser(v)
        if browser is not None:
            try:
                rows.append(
                    ("loopback server + headless Chromium", rate(v, r.q, r.true_forces, a.frames))
                )
            finally:
                browser.terminate()
                browser.wait(10)
        else:
            rows.append(("loopback server + headless Chromium", float("nan")))
    print(f"ForceViewer.show(), bundled SoftHand finger (3 phalanges), {a.frames} updates")
    print(f"{'case':<40}{'updates/s':>12}{'>= 60/s':>10}")
    for name, hz in rows:
        ok = "n/a" if np.isnan(hz) else ("yes" if hz >= 60 else "NO")
        print(f"{name:<40}{hz:>12.0f}{ok:>10}")
    print(f"rerun: .venv/bin/python benchmarks/bench_viewer.py --frames {a.frames}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
