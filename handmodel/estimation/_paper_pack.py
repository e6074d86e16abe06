"""Private: the fingers of the compiled ``"paper"`` kernel packed into flat arrays.

:func:`pack` lays out the parameters of several fingers (their compiled planar chains,
elastic fields, moment arms, limits and thresholds) as the kernel of
:mod:`handmodel.estimation._paper_kernel` reads them: one integer header row and one
float header row per finger, and the per-finger arrays concatenated into one integer
and one float array at the offsets the header gives. Imports no numba: the column
indices are repeated here and checked against the kernel's when it is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import FingerError
from ..model.backends.planar import PlanarChain
from ..terms.elastic import LinearSpring, SoftHandLigament

#: Elastic field kinds (as the kernel's ``ELASTIC_*``).
ELASTIC_NONE, ELASTIC_LIGAMENT, ELASTIC_LINEAR, ELASTIC_GIVEN = 0, 1, 2, 3
#: Integer header width and float header width (as the kernel's ``H_WIDTH``, ``HF_WIDTH``).
H_WIDTH, HF_WIDTH = 22, 4

#: Slack of the joint-limit check [rad], as :meth:`Finger.within_limits`.
LIMIT_TOL = 1e-9

#: Postures beyond this angle [rad] are left to the NumPy path (the trigonometric
#: features keep no precision there; the NumPy path flags their overflow).
MAX_ANGLE = 1e6


def triangular_order(chain: PlanarChain, finger) -> bool | None:
    """``True`` for an upper, ``False`` for a lower triangular map, ``None`` if neither."""
    pattern = np.asarray(
        chain.contact_matrices(finger.contact_points_local, finger.contact_directions_local)[
            "pattern"
        ]
    )
    if not np.any(np.tril(pattern, -1)):
        return True
    if not np.any(np.triu(pattern, 1)):
        return False
    return None


def elastic_kind(field) -> int:
    """The kernel's code for an elastic field (``ELASTIC_GIVEN``: evaluated by NumPy)."""
    if field is None:
        return ELASTIC_NONE
    if type(field) is SoftHandLigament:
        return ELASTIC_LIGAMENT
    if type(field) is LinearSpring:
        return ELASTIC_LINEAR
    return ELASTIC_GIVEN


@dataclass(frozen=True)
class Packed:
    """Kernel inputs for a group of fingers under one gravity mode.

    Attributes:
        H: (F, H_WIDTH) int64 header. HF: (F, HF_WIDTH) float header.
        IP, FP: the concatenated integer and float parameters.
        gmode: 0 no gravity, 1 one gravity vector folded into the maps, 3 per sample.
        sizes: (5,) scratch lengths: features, increments, columns, map entries, n.
        widths: (3,) total coordinates, phalanges, and stored map entries (n > 3).
    """

    H: np.ndarray
    HF: np.ndarray
    IP: np.ndarray
    FP: np.ndarray
    gmode: int
    sizes: np.ndarray
    widths: tuple[int, int, int]


def _elastic_params(field, inc: np.ndarray, n: int) -> list[np.ndarray]:
    """e0..e5 of the kernel (see ``_finger``), each (n,)."""
    zeros = np.zeros(n)
    kind = elastic_kind(field)
    if kind == ELASTIC_LIGAMENT:
        bracket = np.cos(field.beta) + field.P  # as SoftHandLigament._torque
        c4 = 4 * field.k * field.R**2
        # the increment of the chain that is coordinate i alone: its cosine and sine
        # give cos(beta + q_i) and sin(beta + q_i) by angle addition
        unit = np.full(n, -1.0)
        for i in range(n):
            hit = np.flatnonzero(np.all(inc == np.eye(n)[i], axis=1))
            if len(hit):
                unit[i] = hit[0]
        beta = np.broadcast_to(np.asarray(field.beta, float), (n,))
        vals = (bracket, beta, c4, unit, np.cos(beta), np.sin(beta))
        return [np.broadcast_to(np.asarray(v, float), (n,)) for v in vals]
    if kind == ELASTIC_LINEAR:
        k, q0 = (np.broadcast_to(np.asarray(v, float), (n,)) for v in (field.k, field.q0))
        return [k, q0, zeros, zeros, zeros, zeros]
    return [zeros] * 6


def _csr(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column-compressed non-zeros of ``M`` (K, C): colptr, rows, values."""
    cols, rows = np.nonzero(M.T)  # column-major: rows ascending per column
    colptr = np.zeros(M.shape[1] + 1, dtype=np.int64)
    np.cumsum(np.bincount(cols, minlength=M.shape[1]), out=colptr[1:])
    return colptr, rows.astype(np.int64), np.ascontiguousarray(M.T[cols, rows])


def pack(estimators, gs: np.ndarray | None) -> Packed:
    """Pack the fingers of ``estimators`` (each supported by the kernel) for gravity
    ``gs`` (``None``, one (3,) vector, or (N, 3): per sample)."""
    gmode = 0 if gs is None else (1 if gs.ndim == 1 else 3)
    H = np.zeros((len(estimators), H_WIDTH), np.int64)
    HF = np.zeros((len(estimators), HF_WIDTH))
    ints: list[np.ndarray] = []
    floats: list[np.ndarray] = []
    ni = nf = 0
    qoff = moff = aoff = 0
    sizes = np.ones(5, np.int64)

    def put(store, arr, dtype):
        nonlocal ni, nf
        arr = np.ascontiguousarray(np.asarray(arr, dtype).ravel())
        if store is ints:
            at, ni = ni, ni + len(arr)
        else:
            at, nf = nf, nf + len(arr)
        store.append(arr)
        return at

    for row, est in enumerate(estimators):
        fg = est.finger
        chain: PlanarChain = fg.backend
        n, m = fg.n, fg.m
        mats = chain.contact_matrices(fg.contact_points_local, fg.contact_directions_local)
        inc = np.ascontiguousarray(chain._inc, dtype=float).reshape(-1, n)
        steps = np.array(chain._steps, dtype=np.int64).reshape(-1, 3)
        blocks = [mats["A"], mats["points"], mats["directions"]]
        if gmode:
            G = chain.gravity_matrix
            if G is None:
                raise FingerError(f"finger {fg.name!r}: its planar chain has no gravity matrix")
            if gmode == 1:  # folded as the planar chain folds it
                if gs is None:
                    raise FingerError(f"finger {fg.name!r}: folded gravity needs g")
                blocks.append(np.einsum("kcn,c->kn", G, gs))
            elif gmode == 3:
                blocks.append(G.reshape(chain.K, 3 * n))
        colptr, rows, vals = _csr(np.concatenate(blocks, axis=1))
        maps = fg._maps
        tol = est.limit_tol
        lower, upper = np.asarray(fg.lower, float), np.asarray(fg.upper, float)
        H[row] = [
            n, m, len(inc), len(steps), len(colptr) - 1, maps.St.shape[1],
            elastic_kind(est.elastic), bool(triangular_order(chain, fg)), qoff, moff,
            put(floats, inc, float), put(ints, steps, np.int64), put(ints, colptr, np.int64),
            put(ints, rows, np.int64), put(floats, vals, float),
            put(floats, np.concatenate(
                [*_elastic_params(est.elastic, inc, n), est.transmission.r]), float),
            put(floats, maps.St, float), put(floats, maps.c, float),
            put(floats, maps.joint_lower - LIMIT_TOL, float),
            put(floats, maps.joint_upper + LIMIT_TOL, float),
            put(floats, [lower + tol, upper - tol, lower - tol, upper + tol], float),
            aoff if n > 3 else -1,
        ]  # fmt: skip
        ks = float(est.elastic.ks) if elastic_kind(est.elastic) == ELASTIC_LIGAMENT else 0.0
        HF[row] = [ks, est.max_condition, est.clip_tol, MAX_ANGLE]
        qoff, moff = qoff + n, moff + m
        aoff += n * m if n > 3 else 0
        sizes = np.maximum(sizes, [chain.K, max(len(inc), 1), len(colptr) - 1, n * m, max(n, m)])
    IP = np.concatenate(ints) if ints else np.zeros(0, np.int64)
    FP = np.concatenate(floats) if floats else np.zeros(0)
    return Packed(H, HF, IP, FP, gmode, sizes, (qoff, moff, aoff))
