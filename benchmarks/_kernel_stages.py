"""Per-stage profile of the compiled ``"paper"`` kernel (used by ``bench_fused.py``).

The kernel's finger loop compiled with only its first stages
(``_paper_kernel._make_finger(n, upto)``: features; the map's and gravity's columns;
elastic field and ``tau``; limits and stop codes; condition number; the rest: solve,
clipping, residual, flags), run over the same samples with outputs preallocated: the
differences of consecutive rows are the stages' costs. Compiled here without the disk
cache (a few seconds per row).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from _timing import best

from handmodel.estimation import _paper_kernel as K
from handmodel.estimation._stop_kernel import WARM_W
from handmodel.estimation.fused import allocate

STAGES = (
    (1, "features (sines, cosines of the increments)"),
    (2, "+ map and gravity columns"),
    (3, "+ elastic field, tau"),
    (4, "+ joint limits, stop codes"),
    (5, "+ condition number"),
    (9, "+ solve, clip, residual, flags (the kernel)"),
)


def _driver(finger):
    """The kernel's sample loop (``_block``) around one staged finger function."""

    @nb.njit(cache=False, nogil=True, boundscheck=False)
    def run(q, f, g, E_in, H, HF, IP, FP, gmode, sizes, out):
        sub = K.SUB
        scr = K.stage_scratch(sizes, sub, np.zeros((H.shape[0], WARM_W), np.int64))
        count = 0
        for a in range(0, q.shape[0], sub):
            e = min(q.shape[0], a + sub)
            count += finger(a, e, 0, H, HF, IP, FP, q, f, g, E_in, gmode, out, scr)
        return count

    return run


def stage_times(group, q, f, G, repeat: int) -> list[tuple[str, float]]:
    """CPU time [s] of the kernel up to each stage on one finger's samples ``q``."""
    pk = group.packed(G)
    out = allocate(len(q), pk)
    g2 = np.zeros((1, 3))
    E = np.zeros((1, q.shape[1]))
    rows = []
    for upto, label in STAGES:
        run = _driver(K._make_finger(int(pk.H[0, K.H_N]), upto))
        args = (q, f, g2, E, pk.H, pk.HF, pk.IP, pk.FP, pk.gmode, pk.sizes, out)
        rows.append((label, best(lambda: run(*args), repeat)[0]))  # noqa: B023
    return rows
