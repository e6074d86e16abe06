"""A one-hour 1 kHz log through the whole chain in chunks: wall time and peak memory.

Writes a synthetic encoder log of the bundled SoftHand finger (time, motor current,
three joint angles; 3.6 M samples by default) to a temporary folder, chunk by chunk,
then runs ``handmodel estimate --chunk-size`` on it in a fresh process (angles to
coordinates, current to tendon force, the estimate, the forces file written as it goes)
and reports its wall time, CPU time and peak resident memory (``ru_maxrss`` of that
process). The baseline, timed in the same run, is the whole-log path (no
``--chunk-size``) on the first tenth of the log; its memory grows with the log.

    .venv/bin/python benchmarks/bench_long_log.py [--samples 3600000] [--chunk-size 20000]
        [--method paper] [--format npz] [--baseline-fraction 0.1]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "urdf" / "softhand_finger.toml"
RATE = 1000.0  # [Hz]

_CHILD = """
import resource, sys, time
from handmodel import cli
t0, c0 = time.perf_counter(), time.process_time()
rc = cli.main(sys.argv[1:])
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(f"RESULT {rc} {wall} {cpu} {peak}")
"""


def write_log(path: Path, n: int, block: int = 200_000) -> None:
    """A smooth closing and opening every 4 s with noise, written block by block."""
    from handmodel.sensing.chunks import write_table_chunks

    header = ["time [s]", "current [A]", "theta1 [rad]", "theta2 [rad]", "theta3 [rad]"]
    rng = np.random.default_rng(0)

    def blocks():
        for s in range(0, n, block):
            t = np.arange(s, min(n, s + block)) / RATE
            phase = np.sin(np.pi * t / 4.0) ** 2
            theta = 0.15 + np.outer(phase, [0.6, 0.8, 1.0])
            theta += rng.normal(scale=1e-3, size=theta.shape)
            current = 0.2 + 0.6 * phase + rng.normal(scale=0.005, size=len(t))
            yield np.column_stack([t, current, theta])

    write_table_chunks(path, header, blocks(), {"rig": "synthetic 1 kHz"}, rows=n)


def run(log: Path, out: Path, method: str, chunk: int | None) -> tuple[float, float, float]:
    """``handmodel estimate`` in a fresh process: wall [s], CPU [s], peak RSS [MB]."""
    argv = ["estimate", "--model", str(MODEL), "--log", str(log), "--out", str(out)]
    argv += ["--method", method] + (["--friction", "0.5"] if method != "paper" else [])
    if chunk is not None:
        argv += ["--chunk-size", str(chunk)]
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, *argv], capture_output=True, text=True, check=False
    )
    line = next((x for x in proc.stdout.splitlines() if x.startswith("RESULT")), None)
    if line is None or line.split()[1] != "0":
        sys.exit(f"estimate failed:\n{proc.stdout}\n{proc.stderr}")
    _, _, wall, cpu, peak = line.split()
    return float(wall), float(cpu), float(peak)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=3_600_000)
    ap.add_argument("--chunk-size", type=int, default=20_000)
    ap.add_argument(
        "--method", default="paper", choices=["paper", "friction_cone", "located", "auto"]
    )
    ap.add_argument("--format", default="npz", choices=["npz", "csv"])
    ap.add_argument("--baseline-fraction", type=float, default=0.1)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ext = f".{args.format}"
        log, small = tmp / f"log{ext}", tmp / f"log_small{ext}"
        t0 = time.perf_counter()
        write_log(log, args.samples)
        nb = max(1, int(args.samples * args.baseline_fraction))
        write_log(small, nb)
        gen = time.perf_counter() - t0
        size = log.stat().st_size / 1e6
        tiny = tmp / f"log_tiny{ext}"
        write_log(tiny, 1000)
        # compiled kernels cached; the fixed cost: interpreter, libraries, model
        fixed = run(tiny, tmp / f"warm{ext}", args.method, args.chunk_size)
        rows = [("chunked, 1000 samples", 1000, *fixed)]
        wall, cpu, peak = run(log, tmp / f"forces{ext}", args.method, args.chunk_size)
        rows.append((f"chunked ({args.chunk_size})", args.samples, wall, cpu, peak))
        bwall, bcpu, bpeak = run(small, tmp / f"forces_whole{ext}", args.method, None)
        rows.append(("whole log (baseline)", nb, bwall, bcpu, bpeak))
        bchunk = run(small, tmp / f"forces_small{ext}", args.method, args.chunk_size)
        rows.append((f"chunked ({args.chunk_size})", nb, *bchunk))
        out_size = (tmp / f"forces{ext}").stat().st_size / 1e6
    print(
        f"log: {args.samples} samples at {RATE:.0f} Hz ({args.samples / RATE / 3600:.2f} h), "
        f"{size:.0f} MB {args.format}, written in {gen:.1f} s; forces file {out_size:.0f} MB; "
        f"method {args.method}"
    )
    print(
        f"{'path':24s} {'samples':>9s} {'wall [s]':>9s} {'cpu [s]':>8s} {'k samples/s':>12s} "
        f"{'peak RSS [MB]':>14s}"
    )
    for label, n, w, c, p in rows:
        print(f"{label:24s} {n:9d} {w:9.1f} {c:8.1f} {n / w / 1e3:12.1f} {p:14.0f}")
    (_, n1, w1, c1, p1), (_, nw, ww, cw, pw) = rows[1], rows[2]
    print(
        f"\nchunked / whole-log time per sample: CPU {(c1 / n1) / (cw / nw):.2f}, wall "
        f"{(w1 / n1) / (ww / nw):.2f}; peak RSS "
        f"{p1:.0f} MB for {n1} samples chunked, {pw:.0f} MB for {nw} whole; "
        f"{fixed[2]:.0f} MB for 1000 (interpreter, libraries, model)"
    )
    print(
        "\nrerun: .venv/bin/python benchmarks/bench_long_log.py "
        f"--samples {args.samples} --chunk-size {args.chunk_size} --method {args.method} "
        f"--format {args.format}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
