"""Per-stage CPU time of the compiled ``"auto"`` posterior (``bench_auto_speed.py``).

Stages, per sample, on one thread: building the problem and the surface columns; the
weights (the Gaussian evidence of every hypothesis, and the orthant probabilities of
those the bound does not prune, timed again alone on the same inputs, by ``k``); the
draws and their reductions (the whole kernel with the mean minus the weights); the
point estimate (the kernel with the estimator's point minus the kernel with the
mean). Each time is the least of ``repeat`` runs.
"""

from __future__ import annotations

import time

import numba as nb
import numpy as np

from handmodel.estimation import posterior_compiled as pc
from handmodel.estimation._orthant_kernel import log_orthant
from handmodel.estimation._posterior_kernel import constants, scratch, weights
from handmodel.estimation.methods.auto import columns, noise_for, prior_for


@nb.njit
def _weights_loop(B, tau, hk, hidx, hw, hd, hlogp, groups, std, logw, LW, M, CV):
    hconst = constants(hk, hd, hlogp)
    ws = scratch(tau.shape[1], B.shape[2], std.shape[0], hk.shape[0])
    for s in range(tau.shape[0]):
        weights(B[s], tau[s], hk, hidx, hw, hd, hconst, groups, std, logw, LW[s], M[s], CV[s], ws)


@nb.njit
def _orthant_loop(M, CV, K):
    om, oc, inner = np.empty(3), np.empty((3, 3)), np.empty(16)
    t = 0.0
    for i in range(M.shape[0]):
        t += log_orthant(M[i], CV[i], K[i], om, oc, inner)
    return t


def _least(fn, repeat: int) -> float:
    fn()
    out = np.inf
    for _ in range(repeat):
        t = time.process_time()
        fn()
        out = min(out, time.process_time() - t)
    return out


def stages(est, q, f, g, repeat: int = 3) -> list[tuple[str, float, str]]:
    """``(stage, CPU us per sample, note)`` of the compiled posterior on these samples."""
    opts = est.options
    prior = prior_for(est.finger, opts["prior"])
    noise = noise_for(prior, opts["torque_noise"])
    point = opts["point"] or prior.point
    N = len(q)

    def build():
        problem = est.build(q, f, g)
        return problem, columns(problem, est)

    t_build = _least(build, repeat)
    problem, cols = build()
    tau = np.ascontiguousarray(problem.tau, float)
    hyp = pc.hypothesis_arrays(prior)
    B = np.ascontiguousarray(np.concatenate([cols.Na, cols.Nb, cols.T], axis=2), float)
    comps = noise.components(tau.shape[1])
    std = np.ascontiguousarray(np.stack([c[0] for c in comps]), float)
    logw = np.array([c[1] for c in comps])
    H, C = len(hyp.k), len(std)
    LW, M, CV = np.empty((N, C * H)), np.zeros((N, C * H, 3)), np.zeros((N, C * H, 3, 3))
    args = (B, tau, hyp.k, hyp.index, hyp.weight, hyp.variance, hyp.log_prior, hyp.groups)
    t_w = _least(lambda: _weights_loop(*args, std, logw, LW, M, CV), repeat)
    kk = np.broadcast_to(np.tile(hyp.k, C), LW.shape)
    rows, t_orth = [], 0.0
    for k in (2, 3):
        sel = np.isfinite(LW) & (kk == k)
        m_, c_, K = M[sel], CV[sel], np.ascontiguousarray(kk[sel])
        t_k = _least(lambda m_=m_, c_=c_, K=K: _orthant_loop(m_, c_, K), repeat)
        t_orth += t_k
        note = f"{sel.sum() / N:.1f} of {(hyp.k == k).sum() * C} per sample"
        rows.append((f"orthant probabilities, k = {k}", t_k / N * 1e6, note))

    def kernel(pt):
        return lambda: pc.compiled_posterior(
            cols, tau, prior, noise, level=opts["level"], draws=opts["draws"],
            seed=opts["seed"], point=pt, threads=False,
        )  # fmt: skip

    t_mean = _least(kernel("mean"), repeat)
    t_point = _least(kernel(point), repeat) if point != "mean" else t_mean
    out = [("problem and surface columns", t_build / N * 1e6, "")]
    out.append(("Gaussian evidence and bounds", (t_w - t_orth) / N * 1e6, f"{C * H} hypotheses"))
    out += rows
    out.append(("draws and reductions", (t_mean - t_w) / N * 1e6, f"{opts['draws']} draws"))
    out.append((f"point estimate ({point})", (t_point - t_mean) / N * 1e6, ""))
    out.append(("total", (t_build + t_point) / N * 1e6, ""))
    return out
