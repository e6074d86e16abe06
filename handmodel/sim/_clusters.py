"""k-means with one fixed centre: the candidate explanations of :mod:`handmodel.sim.fit_prior`."""

from __future__ import annotations

import numpy as np


def kmeans_fixed(
    points: np.ndarray, fixed: np.ndarray, count: int, *, seed: int = 0, iterations: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` centres of ``points`` (P, d): ``fixed`` (d,) first, which never moves,
    and ``count - 1`` free ones (Lloyd's iterations from a seeded k-means++ start).

    Returns:
        ``(centres (K, d), labels (P,))``, ``K = min(count, 1 + P)``; a free centre
        left without points is dropped.
    """
    pts = np.asarray(points, float).reshape(len(points), -1)
    fixed = np.asarray(fixed, float).reshape(1, -1)
    K = max(1, min(int(count), 1 + len(pts)))
    rng = np.random.default_rng(seed)
    centres = fixed.copy()
    while len(centres) < K:  # k-means++: far from the centres so far, by chance
        d2 = ((pts[:, None, :] - centres[None]) ** 2).sum(-1).min(axis=1)
        if d2.sum() <= 0:
            break
        centres = np.vstack([centres, pts[rng.choice(len(pts), p=d2 / d2.sum())]])
    labels = np.zeros(len(pts), int)
    for _ in range(int(iterations)):
        labels = ((pts[:, None, :] - centres[None]) ** 2).sum(-1).argmin(axis=1)
        new = centres.copy()
        for i in range(1, len(centres)):
            if np.any(labels == i):
                new[i] = pts[labels == i].mean(axis=0)
        if np.allclose(new, centres):
            break
        centres = new
    keep = np.array([i == 0 or np.any(labels == i) for i in range(len(centres))], bool)
    centres = centres[keep]
    labels = ((pts[:, None, :] - centres[None]) ** 2).sum(-1).argmin(axis=1)
    return centres, labels
