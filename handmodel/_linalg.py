"""Batched linear algebra for many small matrices: condition numbers and square solves.

NumPy's batched SVD and solve call LAPACK once per matrix, which costs about 1.2 us
(SVD) and 0.17 us (solve) per 3 x 3 sample. For the small contact maps of a finger these
functions use closed forms where they are exact, and work in chunks so the memory stays
linear in N:

* :func:`condition`: the 2-norm condition number ``sigma_max / sigma_min``. For 2 x 2
  matrices ``sigma_max`` in closed form and ``sigma_min = |det| / sigma_max``. For 3 x 3,
  ``sigma_max(A) sigma_max(A^-1)``, with ``A^-1`` written out where the matrix is exactly
  triangular (LAPACK's inverse otherwise) and each ``sigma_max^2`` the largest
  eigenvalue of a symmetric 3 x 3 Gram matrix in closed form (Smith's trigonometric
  formula, with a deflation to a 2 x 2 block where that eigenvalue is not the isolated
  one, so that clustered singular values keep full accuracy). The relative error is of
  order ``eps * cond``, as for LAPACK's SVD, which larger matrices use.
* :func:`solve_square`: back (forward) substitution where every sample is exactly upper
  (lower) triangular, as the contact map of a serial finger is; LU otherwise; the
  minimum-norm solution for samples that are exactly singular.
"""

from __future__ import annotations

import numpy as np

#: Samples per chunk.
CHUNK = 8192


def _chunks(N: int, size: int = 0):
    size = size or CHUNK
    for s in range(0, N, size):
        yield s, min(N, s + size)


def _lambda_max_sym3(b00, b11, b22, b01, b02, b12) -> np.ndarray:
    """Largest eigenvalue of symmetric 3 x 3 matrices given by their (C,) entries.

    Smith's trigonometric formula on the deviatoric part ``K = B - q I``. The formula is
    accurate for the eigenvalue that is isolated from the other two: the largest when
    ``r = det(K) / (2 p^3) >= 0``, the smallest otherwise. In the second case the
    largest is taken from the 2 x 2 block of ``B`` orthogonal to the smallest one's
    eigenvector (a cross product of two rows of ``B - lambda_3 I``), whose top
    eigenvalue has a cancellation-free closed form.
    """
    q = (b00 + b11 + b22) / 3.0
    d0, d1, d2 = b00 - q, b11 - q, b22 - q
    off = b01 * b01 + b02 * b02 + b12 * b12
    p = np.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * off) / 6.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        det = (
            d0 * (d1 * d2 - b12 * b12)
            - b01 * (b01 * d2 - b12 * b02)
            + b02 * (b01 * b12 - d1 * b02)
        )
        r = np.clip(det / (2.0 * p * p * p), -1.0, 1.0)
    r = np.where(p > 0, r, 1.0)
    phi = np.arccos(r) / 3.0
    lam = q + 2.0 * p * np.cos(phi)
    low = np.flatnonzero(r < 0)
    if len(low):
        lam3 = q[low] + 2.0 * p[low] * np.cos(phi[low] + 2.0 * np.pi / 3.0)
        top = _top_of_complement(b00[low], b11[low], b22[low], b01[low], b02[low], b12[low], lam3)
        lam[low] = np.where(np.isfinite(top), top, lam[low])
    return lam


def _top_of_complement(b00, b11, b22, b01, b02, b12, lam3) -> np.ndarray:
    """Largest eigenvalue of B from the block orthogonal to the eigenvector of ``lam3``
    (``nan`` where that eigenvector cannot be formed)."""
    m00, m11, m22 = b00 - lam3, b11 - lam3, b22 - lam3
    # cross products of pairs of rows of M = B - lam3 I (symmetric): all along the
    # eigenvector; summed with aligned signs, the sum is at least as long as the longest
    x0, y0, z0 = b01 * b12 - b02 * m11, b02 * b01 - m00 * b12, m00 * m11 - b01 * b01
    x1, y1, z1 = b01 * m22 - b02 * b12, b02 * b02 - m00 * m22, m00 * b12 - b01 * b02
    x2, y2, z2 = m11 * m22 - b12 * b12, b12 * b02 - b01 * m22, b01 * b12 - m11 * b02
    s = np.copysign(1.0, x0 * x1 + y0 * y1 + z0 * z1)
    x0, y0, z0 = x0 + s * x1, y0 + s * y1, z0 + s * z1
    s = np.copysign(1.0, x0 * x2 + y0 * y2 + z0 * z2)
    x0, y0, z0 = x0 + s * x2, y0 + s * y2, z0 + s * z2
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.sqrt(x0 * x0 + y0 * y0 + z0 * z0)
        ex, ey, ez = x0 * inv, y0 * inv, z0 * inv
        # an orthonormal pair u, w completing e (Duff et al. 2017, branch-free)
        sg = np.copysign(1.0, ez)
        a = -1.0 / (sg + ez)
        b = ex * ey * a
        ux, uy, uz = 1.0 + sg * ex * ex * a, sg * b, -sg * ex
        wx, wy, wz = b, sg + ey * ey * a, -ey
        bux = b00 * ux + b01 * uy + b02 * uz
        buy = b01 * ux + b11 * uy + b12 * uz
        buz = b02 * ux + b12 * uy + b22 * uz
        bwx = b00 * wx + b01 * wy + b02 * wz
        bwy = b01 * wx + b11 * wy + b12 * wz
        bwz = b02 * wx + b12 * wy + b22 * wz
        a = ux * bux + uy * buy + uz * buz
        b = ux * bwx + uy * bwy + uz * bwz
        c = wx * bwx + wy * bwy + wz * bwz
        h = 0.5 * (a - c)
    return 0.5 * (a + c) + np.sqrt(h * h + b * b)


def _gram_top(a) -> np.ndarray:
    """Largest eigenvalue of ``M^T M`` for M given as 9 (C,) entries ``a[3 i + j]``."""

    def dot(j, k):
        return a[j] * a[k] + a[3 + j] * a[3 + k] + a[6 + j] * a[6 + k]

    return _lambda_max_sym3(dot(0, 0), dot(1, 1), dot(2, 2), dot(0, 1), dot(0, 2), dot(1, 2))


def _inverse_triangular3(a, kind: str):
    """Entries of the inverse of exactly triangular 3 x 3 matrices (9 (C,) arrays)."""
    if kind == "lower":  # inv(L) = inv(L^T)^T
        t = _inverse_triangular3([a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]], "upper")
        return [t[0], t[3], t[6], t[1], t[4], t[7], t[2], t[5], t[8]]
    u00, u01, u02, u11, u12, u22 = a[0], a[1], a[2], a[4], a[5], a[8]
    with np.errstate(divide="ignore", invalid="ignore"):
        i00, i11, i22 = 1.0 / u00, 1.0 / u11, 1.0 / u22
        i12 = -u12 * i22 * i11
        i01 = -u01 * i11 * i00
        i02 = -(u01 * i12 + u02 * i22) * i00
    z = np.zeros_like(u00)
    return [i00, i01, i02, z, i11, i12, z, z, i22]


def _condition3(A: np.ndarray) -> np.ndarray:
    C = len(A)
    a = A.reshape(C, 9).T.copy()  # entries A[i, j] = a[3 i + j] (a copy: scaled below)
    scale = np.abs(a).max(axis=0)
    a /= np.where(scale > 0, scale, 1.0)
    kind = _triangular(A)
    if kind:
        singular = np.any(np.diagonal(A, 0, 1, 2) == 0, axis=1)
        inv = _inverse_triangular3(a, kind)
    else:
        try:
            inv = np.linalg.inv(a.T.reshape(C, 3, 3)).reshape(C, 9).T
        except np.linalg.LinAlgError:  # an exactly singular sample in this chunk
            return _condition_svd(A)
        singular = np.zeros(C, bool)
    la = _gram_top(a)
    with np.errstate(invalid="ignore", over="ignore"):
        li = _gram_top(inv)
        cond = np.sqrt(np.maximum(la, 0.0) * np.maximum(li, 0.0))
    bad = singular | ~np.isfinite(cond)
    return np.where(bad, np.inf, np.maximum(cond, 1.0))


def _condition_svd(A: np.ndarray) -> np.ndarray:
    sv = np.linalg.svd(A, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sv[:, -1] > 0, sv[:, 0] / sv[:, -1], np.inf)


def _condition2(A: np.ndarray) -> np.ndarray:
    a, b, c, d = np.ascontiguousarray(A.reshape(len(A), 4).T)
    scale = np.abs(A).max(axis=(1, 2))
    scale = np.where(scale > 0, scale, 1.0)
    a, b, c, d = a / scale, b / scale, c / scale, d / scale
    s1 = 0.5 * (np.sqrt((a + d) ** 2 + (c - b) ** 2) + np.sqrt((a - d) ** 2 + (b + c) ** 2))
    det = a * d - b * c
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = s1 * s1 / np.abs(det)
    return np.where(det != 0, np.maximum(cond, 1.0), np.inf)


def condition(A: np.ndarray) -> np.ndarray:
    """2-norm condition numbers of (N, n, m) matrices (``inf`` where singular)."""
    N, n, m = A.shape
    out = np.empty(N)
    if n == m == 1:
        out[:] = np.where(A[:, 0, 0] != 0, 1.0, np.inf)
        return out
    for s, e in _chunks(N):
        a = A[s:e]
        if n == m == 2:
            out[s:e] = _condition2(a)
        elif n == m == 3:
            out[s:e] = _condition3(a)
        else:
            out[s:e] = _condition_svd(a)
    return out


def _triangular(A: np.ndarray) -> str:
    """``"upper"`` / ``"lower"`` if every matrix is exactly so, else ``""``."""
    n = A.shape[1]
    if n == 1:
        return "upper"
    lo = np.tril_indices(n, -1)
    if not np.any(A[:, lo[0], lo[1]]):
        return "upper"
    if not np.any(A[:, lo[1], lo[0]]):
        return "lower"
    return ""


def _substitute(A: np.ndarray, b: np.ndarray, kind: str) -> np.ndarray:
    n = A.shape[1]
    x = np.empty_like(b)
    order = range(n - 1, -1, -1) if kind == "upper" else range(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in order:
            rest = slice(i + 1, n) if kind == "upper" else slice(0, i)
            s = b[:, i] - np.einsum("nj,nj->n", A[:, i, rest], x[:, rest])
            x[:, i] = s / A[:, i, i]
    return x


def solve_square(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``A x = b`` for (N, n, n) ``A`` and (N, n) ``b``.

    Samples that are exactly singular get the minimum-norm (pseudo-inverse) solution.
    """
    N = len(A)
    out = np.empty_like(b, dtype=float)
    for s, e in _chunks(N):
        a, rhs = A[s:e], b[s:e]
        kind = _triangular(a)
        if kind:
            x = _substitute(a, rhs, kind)
            bad = ~np.all(np.isfinite(x), axis=1) | np.any(np.diagonal(a, 0, 1, 2) == 0, axis=1)
        else:
            try:
                x = np.linalg.solve(a, rhs[..., None])[..., 0]
                bad = np.zeros(len(a), bool)
            except np.linalg.LinAlgError:
                x = np.einsum("nij,nj->ni", np.linalg.pinv(a), rhs)
                bad = np.zeros(len(a), bool)
        if np.any(bad):
            x[bad] = np.einsum("nij,nj->ni", np.linalg.pinv(a[bad]), rhs[bad])
        out[s:e] = x
    return out


def pinv_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minimum-norm least-squares solutions ``pinv(A) b``, (N, n, m) and (N, n) -> (N, m)."""
    out = np.empty((len(A), A.shape[2]))
    for s, e in _chunks(len(A)):
        out[s:e] = np.einsum("nij,nj->ni", np.linalg.pinv(A[s:e]), b[s:e])
    return out


def norms(x: np.ndarray) -> np.ndarray:
    """Euclidean norms along the last axis, scaled so that squaring cannot overflow:
    finite wherever the norm itself is representable (``inf`` beyond, NaN for NaN)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        scale = (
            np.max(np.abs(x), axis=-1, keepdims=True)
            if x.shape[-1]
            else np.ones((*x.shape[:-1], 1))
        )
        safe = np.where((scale > 0) & np.isfinite(scale), scale, 1.0)
        out = safe[..., 0] * np.sqrt(np.sum((x / safe) ** 2, axis=-1))
    return np.where(np.isfinite(scale[..., 0]) | np.isnan(scale[..., 0]), out, np.inf)
