"""Which readings of Sec. V reproduce Fig. 4's worst case?

Sec. V leaves open how its error index is formed, where the moment ``M`` acts, how
``gamma`` enters the force, which equilibria are scored and the finger's lengths. A
:class:`Reading` fixes one choice on each axis (:data:`AXES`); :func:`fig4_readings`
runs the Fig. 4 protocol (:func:`handmodel.paper.fig4.fig4_sweep`) once per physical
scenario (moment, gamma, geometry), scores it under every error measure and exclusion
rule, and reports for every reading the three worst cases (``|gamma| <= 0.3``, with
and without ``M``), the largest mean errors and the fraction of cases excluded, beside
the paper's statements (:data:`handmodel.paper.fig4.PAPER_FIG4`). Nothing here is
fitted: every choice is a discrete reading of the text, enumerated in full.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np

from .._optional import progress as progress_bar
from ..exceptions import ParameterError
from ._common import PHALANX_NAMES, write_json, write_text
from ._error_measures import MEASURES, error_index
from .fig4 import GAMMA_READINGS, MOMENT_READINGS, PAPER_FIG4, Fig4Result, Fig4Setup, fig4_sweep

__all__ = [
    "AXES",
    "BASELINE",
    "EXCLUSIONS",
    "GEOMETRIES",
    "Reading",
    "ReadingsResult",
    "fig4_readings",
    "readings_grid",
    "reproduce_fig4_readings",
    "score",
]

#: Phalanx geometry readings: name -> (L [m], D [m], description). Sec. V gives none.
GEOMETRIES: dict[str, tuple[float, float, str]] = {
    "bundled": (
        0.009,
        0.013,
        "the bundled SoftHand finger: L = 9 mm between joint axes, D = 13 mm",
    ),
    "pitch": (0.022, 0.013, "L = 22 mm, the bundled phalanx pitch L + D read as L; D = 13 mm"),
    "long": (0.030, 0.013, "L = 30 mm (a human-sized phalanx), D = 13 mm"),
}

#: Which equilibria are scored: name -> description.
EXCLUSIONS: dict[str, str] = {
    "stops": "not scored: equilibria with a joint on a stop (the estimator's balance has "
    "no stop reaction) and unconverged ones",
    "scored": "every converged equilibrium scored, those on a stop too",
    "stops_invalid": "as 'stops', and cases whose unclipped estimate has a component below "
    "-1e-9 N (eq. 15 flags the solution invalid)",
}

#: Tolerance [N] under which an unclipped estimate counts as negative (``stops_invalid``).
NEGATIVE_TOLERANCE = 1e-9

#: The reading axes: field of :class:`Reading` -> {choice: description}.
AXES: dict[str, dict[str, str]] = {
    "measure": MEASURES,
    "moment_on": MOMENT_READINGS,
    "gamma_form": GAMMA_READINGS,
    "geometry": {k: v[2] for k, v in GEOMETRIES.items()},
    "exclusion": EXCLUSIONS,
}

#: Paper's bound on the worst case for |gamma| <= 0.3 [-], and the tolerance [-] within
#: which a largest mean error is said to match the paper's 0.6 / 0.8 / 1.0.
BOUND = PAPER_FIG4["worst_case_bound_for_abs_gamma_le_0.3"]
MEAN_TOLERANCE = 0.1


@dataclass(frozen=True)
class Reading:
    """One reading of Sec. V: one choice per axis of :data:`AXES`.

    Attributes:
        measure: The error index, a key of :data:`handmodel.paper._error_measures.MEASURES`.
        moment_on: Where ``M`` acts, a key of :data:`handmodel.paper.fig4.MOMENT_READINGS`.
        gamma_form: How ``gamma`` enters, a key of :data:`handmodel.paper.fig4.GAMMA_READINGS`.
        geometry: Phalanx lengths, a key of :data:`GEOMETRIES`.
        exclusion: Which equilibria are scored, a key of :data:`EXCLUSIONS`.
    """

    measure: str = "stacked"
    moment_on: str = "phalanx"
    gamma_form: str = "tangent"
    geometry: str = "bundled"
    exclusion: str = "stops"

    def __post_init__(self) -> None:
        for f in fields(self):
            value, choices = getattr(self, f.name), AXES[f.name]
            if value not in choices:
                raise ParameterError(f"{f.name} must be one of {sorted(choices)}, got {value!r}")

    @property
    def label(self) -> str:
        """``measure / moment_on / gamma_form / geometry / exclusion``."""
        return " / ".join(getattr(self, f.name) for f in fields(self))

    def setup(self, grid: Fig4Setup) -> Fig4Setup:
        """``grid`` with this reading's physical choices (moment, gamma, lengths)."""
        L, D, _ = GEOMETRIES[self.geometry]
        return replace(grid, moment_on=self.moment_on, gamma_form=self.gamma_form, L=L, D=D)


#: The reading :mod:`handmodel.paper.fig4` uses.
BASELINE = Reading()


def readings_grid(quick: bool = False) -> Fig4Setup:
    """The sweep grid of the readings: coarser than Fig. 4's (18 scenarios are run).

    ``gamma`` keeps +-0.3 and +-pi/4 (the worst case and the largest mean need them);
    ``F``, ``f`` keep their ends and middle, ``M`` the printed [-2, 2] N mm in 1 N mm steps.
    ``quick``: gamma {+-pi/4, +-0.3, 0}, the ends of F, f and M.
    """
    if quick:
        return Fig4Setup(
            gammas=(-math.pi / 4, -0.3, 0.0, 0.3, math.pi / 4),
            forces=(0.25, 0.75),
            tendon=(25.0, 75.0),
            moments=(-2e-3, 0.0, 2e-3),
        )
    return Fig4Setup(
        gammas=(-math.pi / 4, -0.6, -0.45, -0.3, -0.15, 0.0, 0.15, 0.3, 0.45, 0.6, math.pi / 4),
        forces=(0.25, 0.5, 0.75),
        tendon=(25.0, 50.0, 75.0),
        moments=(-2e-3, -1e-3, 0.0, 1e-3, 2e-3),
    )


def score(result: Fig4Result, measure: str, exclusion: str) -> dict:
    """The Fig. 4 statements of one sweep under one error measure and exclusion rule.

    Returns:
        Per phalanx name: ``worst_all_M`` and ``worst_M_0`` (largest index over
        ``|gamma| <= 0.3``, every ``M`` or ``M = 0``), ``largest_mean_M_0`` (largest over
        gamma of the mean over ``F``, ``f`` at ``M = 0``), ``error_at_0`` (largest at
        ``gamma = 0``, ``M = 0``), ``excluded`` (fraction of cases not scored); NaN where
        no case is left.
    """
    if exclusion not in EXCLUSIONS:
        raise ParameterError(f"exclusion must be one of {sorted(EXCLUSIONS)}, got {exclusion!r}")
    s = result.setup
    g = np.asarray(s.gammas)
    small = np.abs(g) <= 0.3 + 1e-12
    zero = np.isclose(g, 0.0)
    m0 = s.moments.index(0.0)
    raw, estimate = result.raw, result.estimate
    normal, tangential = result.normal, result.tangential
    if raw is None or estimate is None or normal is None or tangential is None:
        raise ParameterError(
            "the Fig. 4 result has no per-case estimates to score: run fig4_sweep()"
        )
    out = {}
    with warnings.catch_warnings():  # all-NaN slices stay NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        for j, name in enumerate(PHALANX_NAMES):
            err = error_index(measure, estimate[j], j, normal, tangential)
            keep = result.converged[j].copy()
            if exclusion != "scored":
                keep &= ~result.at_stop[j]
            if exclusion == "stops_invalid":
                keep &= raw[j].min(axis=-1) >= -NEGATIVE_TOLERANCE
            e = np.where(keep, err, np.nan)
            mean0 = np.nanmean(e[..., m0].reshape(len(g), -1), axis=1)
            out[name] = {
                "worst_all_M": float(np.nanmax(e[small])),
                "worst_M_0": float(np.nanmax(e[small][..., m0])),
                "largest_mean_M_0": float(np.nanmax(mean0)),
                "error_at_0": float(np.nanmax(e[zero][..., m0])) if zero.any() else math.nan,
                "excluded": float(1.0 - keep.mean()),
            }
    return out


def _verdict(numbers: dict) -> dict:
    """Which of the paper's statements a reading's numbers satisfy."""
    paper_mean = PAPER_FIG4["largest_mean_error"]
    worst = [numbers[n]["worst_all_M"] for n in PHALANX_NAMES]
    worst0 = [numbers[n]["worst_M_0"] for n in PHALANX_NAMES]
    means = [numbers[n]["largest_mean_M_0"] for n in PHALANX_NAMES]
    return {
        "worst_all_M_below_bound": bool(all(w < BOUND for w in worst)),
        "worst_M_0_below_bound": bool(all(w < BOUND for w in worst0)),
        "means_within_tolerance": bool(
            all(abs(m - paper_mean[n]) <= MEAN_TOLERANCE for m, n in zip(means, PHALANX_NAMES))
        ),
    }


@dataclass(frozen=True)
class ReadingsResult:
    """Every reading's numbers.

    Attributes:
        grid: The sweep grid (its physical fields are replaced per reading).
        rows: One dict per reading: ``reading`` (its choices), ``label``, ``numbers``
            (see :func:`score`) and ``verdict`` (which paper statements hold).
        max_residual: Largest equilibrium stationarity over every sweep [N m].
    """

    grid: Fig4Setup
    rows: tuple[dict, ...]
    max_residual: float

    def row(self, reading: Reading) -> dict:
        """The row of one reading.

        Raises:
            ParameterError: That reading was not run.
        """
        for r in self.rows:
            if r["label"] == reading.label:
                return r
        raise ParameterError(f"reading {reading.label!r} was not run")

    def one_at_a_time(self) -> list[dict]:
        """The baseline row, then every row differing from it on exactly one axis."""
        base = asdict(BASELINE)
        out = [self.row(BASELINE)]
        for r in self.rows:
            diff = [k for k, v in r["reading"].items() if v != base[k]]
            if len(diff) == 1:
                out.append(r)
        return out

    def reproducing(self, statement: str = "worst_all_M_below_bound") -> list[dict]:
        """The rows whose verdict holds ``statement``."""
        return [r for r in self.rows if r["verdict"][statement]]

    def to_dict(self) -> dict:
        """Axes, grid, the paper's values and every row, JSON-ready."""
        return {
            "paper": PAPER_FIG4,
            "axes": AXES,
            "baseline": asdict(BASELINE),
            "grid": {
                "gamma_rad": self.grid.gammas,
                "F_N": self.grid.forces,
                "tendon_N": self.grid.tendon,
                "M_Nm": self.grid.moments,
            },
            "grid_setup": self.grid.reading(),
            "grid_setup_note": "the baseline's setup; each reading replaces moment_on, "
            "gamma_form, L and D",
            "bound": BOUND,
            "mean_tolerance": MEAN_TOLERANCE,
            "max_equilibrium_residual_Nm": self.max_residual,
            "counts": {
                "readings": len(self.rows),
                **{k: len(self.reproducing(k)) for k in self.rows[0]["verdict"]},
            },
            "rows": list(self.rows),
        }

    def table(self, rows: list[dict] | None = None) -> str:
        """A Markdown table of ``rows`` (default: :meth:`one_at_a_time`) beside the paper."""
        rows = self.one_at_a_time() if rows is None else rows
        base = asdict(BASELINE)
        paper_mean = PAPER_FIG4["largest_mean_error"]
        head = (
            "| reading (changed from the baseline) | worst, \\|gamma\\| <= 0.3, all M "
            "| worst, M = 0 | largest mean, M = 0 | excluded |\n|---|---|---|---|---|\n"
            f"| paper | < {BOUND:g} / < {BOUND:g} / < {BOUND:g} | - | "
            + " / ".join(f"{paper_mean[n]:g}" for n in PHALANX_NAMES)
            + " | not stated |\n"
        )
        lines = []
        for r in rows:
            diff = [f"{k} = {v}" for k, v in r["reading"].items() if v != base[k]]
            name = ", ".join(diff) or "baseline: " + r["label"]
            nums = r["numbers"]

            def cell(key, nums=nums):
                return " / ".join(f"{nums[n][key]:.2f}" for n in PHALANX_NAMES)

            excl = " / ".join(f"{100 * nums[n]['excluded']:.0f} %" for n in PHALANX_NAMES)
            lines.append(
                f"| {name} | {cell('worst_all_M')} | {cell('worst_M_0')} "
                f"| {cell('largest_mean_M_0')} | {excl} |"
            )
        return head + "\n".join(lines) + "\n"


def fig4_readings(
    quick: bool = False,
    *,
    progress: bool | None = None,
    readings: list[Reading] | None = None,
) -> ReadingsResult:
    """Run every reading (or ``readings``): one sweep per physical scenario, scored
    under each measure and exclusion rule asked for.

    Args:
        quick: The small grid of :func:`readings_grid`.
        progress: Show a progress bar (default: when on a terminal).
        readings: The readings to run; default: the full product of :data:`AXES`
            (5 x 3 x 2 x 3 x 3 = 270 readings, 18 sweeps).
    """
    if readings is None:
        readings = [Reading(*c) for c in itertools.product(*(list(v) for v in AXES.values()))]
    if not readings:
        raise ParameterError("readings is empty; give at least one Reading (or None for all)")
    grid = readings_grid(quick)
    by_scenario: dict[tuple, list[Reading]] = {}
    for r in readings:
        by_scenario.setdefault((r.moment_on, r.gamma_form, r.geometry), []).append(r)
    rows, worst = [], 0.0
    for scenario in progress_bar(list(by_scenario), progress, desc="Fig. 4 readings"):
        group = by_scenario[scenario]
        result = fig4_sweep(group[0].setup(grid), progress=False)
        worst = max(worst, result.max_residual)
        for r in group:
            numbers = score(result, r.measure, r.exclusion)
            rows.append(
                {
                    "reading": asdict(r),
                    "label": r.label,
                    "numbers": numbers,
                    "verdict": _verdict(numbers),
                }
            )
    return ReadingsResult(grid=grid, rows=tuple(rows), max_residual=worst)


def reproduce_fig4_readings(
    out, *, quick: bool = False, progress: bool | None = None
) -> list[Path]:
    """Run every reading and write ``fig4_readings.json`` (every row) and
    ``fig4_readings.md`` (the one-at-a-time table, then the readings that keep the
    worst case with ``M`` under the paper's bound) under ``out``; returns the paths."""
    res = fig4_readings(quick, progress=progress)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md = res.table() + "\nReadings with every worst case (all M) under the bound:\n\n"
    hits = res.reproducing()
    md += res.table(hits) if hits else "none\n"
    return [
        write_json(out / "fig4_readings.json", res.to_dict()),
        write_text(out / "fig4_readings.md", md),
    ]
