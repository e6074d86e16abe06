"""What every free-closure fit reports: residuals per sample and joint, their rms, and
the Fig. 9 plot of the fitted torque against the measured one."""

from __future__ import annotations

import numpy as np

from .._optional import save_figure
from ..exceptions import OptionalDependencyError


class FitReport:
    """Shared read-outs of a fit with ``method``, ``residuals``, ``target``, ``model``
    ((N, n) [N m]) and ``used`` ((N, n) bools or ``None`` for all)."""

    method: str
    residuals: np.ndarray
    target: np.ndarray
    model: np.ndarray
    used: np.ndarray | None

    @property
    def rms(self) -> np.ndarray:
        """(n,) root-mean-square torque residual per joint over the samples used [N m]."""
        used = self._used()
        return np.sqrt(np.sum(self.residuals**2 * used, axis=0) / np.sum(used, axis=0))

    @property
    def max_error(self) -> float:
        """Largest torque residual over the samples used [N m]."""
        return float(np.max(np.abs(self.residuals) * self._used()))

    def _used(self) -> np.ndarray:
        return np.ones(self.residuals.shape, bool) if self.used is None else self.used

    def plot(self, path, time=None, names=None):
        """Fig. 9: the elastic torque of the fit against ``r f - G`` (``r alpha_M i`` in
        a horizontal finger) over time, per joint; saved to ``path`` (PNG).

        Raises:
            OptionalDependencyError: matplotlib missing.
            OutputError: ``path`` names no image format or cannot be written.
        """
        try:
            from matplotlib.figure import Figure
        except ImportError as e:
            raise OptionalDependencyError("matplotlib", "plot", "the Fig. 9 plot") from e
        N, n = self.residuals.shape
        t = np.arange(N) if time is None else np.asarray(time, float)
        fig = Figure(figsize=(7, 1.8 * n + 0.8))
        axes = np.atleast_1d(fig.subplots(n, 1, sharex=True))
        for i, ax in enumerate(axes):
            label = names[i] if names else f"joint {i + 1}"
            ax.plot(t, self.target[:, i] * 1e3, "k-", lw=1.5, label="r f - G (measured)")
            ax.plot(t, self.model[:, i] * 1e3, "r--", lw=1.2, label="E(q) (fitted)")
            ax.set_ylabel(f"{label}\n[mN m]")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper left", fontsize=8)
        axes[-1].set_xlabel("time [s]" if time is not None else "sample")
        fig.suptitle(
            f"free closure, {self.method}: rms error "
            + ", ".join(f"{v * 1e3:.3g}" for v in self.rms)
            + " mN m"
        )
        return save_figure(fig, path, dpi=110, what="calibration plot")
