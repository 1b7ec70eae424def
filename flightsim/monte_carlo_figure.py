"""`DIR/figures/monte_carlo.png`: the Monte Carlo runs at a glance, thresholds marked.

Four panels: the distribution (CDF) of the arrival spread and of every UAV's |arrival error| with
the allowed value and the 95th percentile; the spread and each UAV's signed arrival error against
the run's tailwind error (the forecast error along the routes, + tailwind; colour of the spread:
the wind speed error; failed runs ringed). Drawn with matplotlib's
object API on the Agg canvas, like flightsim/figures.py.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from flightsim.monte_carlo import RunSummary
from planner.files.folder import PlanFolder
from planner.world.scenario import FlightChecks

DPI = 130
FAIL_COLOUR = "#d62728"
LIMIT_COLOUR = "#444444"


def _cdf(ax, values: np.ndarray, colour: str, label: str | None = None) -> None:
    v = np.sort(values)
    ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=colour, lw=1.8, label=label)


def _mark(ax, values: np.ndarray, limit: float, unit: str) -> None:
    ax.axvline(limit, color=LIMIT_COLOUR, ls="--", lw=1.2, label=f"allowed {limit:g} {unit}")
    if values.size:
        p95 = float(np.percentile(values, 95.0))
        ax.axvline(p95, color="#1f77b4", ls=":", lw=1.5, label=f"p95 {p95:.2f} {unit}")
    ax.axhline(0.95, color="#bbbbbb", lw=0.8)
    ax.set_ylim(0.0, 1.02)
    ax.set_ylabel("fraction of runs")
    ax.grid(alpha=0.3)


def monte_carlo_figure(runs: list[RunSummary], flight: FlightChecks, title: str) -> Figure:
    fig = Figure(figsize=(12.0, 8.4))
    axes = fig.subplots(2, 2)
    names = [n for n, _ in runs[0].arrival_errors_s]
    colours = [f"C{i + 2}" for i in range(len(names))]
    spread = np.array([r.arrival_spread_s for r in runs if r.arrival_spread_s is not None], dtype=float)
    errors = {
        n: np.array([dict(r.arrival_errors_s)[n] for r in runs if dict(r.arrival_errors_s)[n] is not None], dtype=float)
        for n in names
    }
    all_abs = np.abs(np.concatenate([*errors.values(), np.zeros(0)]))

    ax = axes[0, 0]
    if spread.size:
        _cdf(ax, spread, "#1f77b4")
    _mark(ax, spread, flight.max_arrival_spread_s, "s")
    ax.set_xlabel("arrival spread (s)")
    ax.set_title("Arrival spread (latest - earliest UAV)")
    ax.set_xlim(left=0.0, right=max(flight.max_arrival_spread_s, float(spread.max(initial=0.0))) * 1.1)
    ax.legend(loc="lower right", fontsize=8)

    ax = axes[0, 1]
    for n, c in zip(names, colours, strict=True):
        if errors[n].size:
            _cdf(ax, np.abs(errors[n]), c, label=n)
    _mark(ax, all_abs, flight.max_arrival_error_s, "s")
    ax.set_xlabel("|arrival - planned arrival| (s)")
    ax.set_title("Arrival error per UAV (p95 over all UAVs)")
    ax.set_xlim(left=0.0, right=max(flight.max_arrival_error_s, float(all_abs.max(initial=0.0))) * 1.1)
    ax.legend(loc="lower right", fontsize=8)

    tail = np.array([r.draws.tailwind_error_mps for r in runs])
    dv = np.array([r.draws.forecast_error.speed_error_mps for r in runs])
    failed = np.array([not r.passed for r in runs])
    lim = max(flight.forecast_error_speed_mps, 0.1)

    ax = axes[1, 0]
    has = np.array([r.arrival_spread_s is not None for r in runs])
    sp = np.array([r.arrival_spread_s if r.arrival_spread_s is not None else np.nan for r in runs], dtype=float)
    sc = ax.scatter(tail[has], sp[has], c=dv[has], cmap="coolwarm", vmin=-lim, vmax=lim, s=22, edgecolors="none")
    if (failed & has).any():
        ax.scatter(
            tail[failed & has],
            sp[failed & has],
            s=60,
            facecolors="none",
            edgecolors=FAIL_COLOUR,
            linewidths=1.0,
            label="failed run (any check)",
        )
        ax.legend(loc="upper center", fontsize=8)
    ax.axhline(flight.max_arrival_spread_s, color=LIMIT_COLOUR, ls="--", lw=1.2)
    ax.set_xlabel("tailwind error along the routes (m/s)")
    ax.set_ylabel("arrival spread (s)")
    ax.set_title("Spread against the wind error")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    fig.colorbar(sc, ax=ax, label="wind speed error dv (m/s)")

    ax = axes[1, 1]
    for n, c in zip(names, colours, strict=True):
        e = np.array(
            [dict(r.arrival_errors_s)[n] if dict(r.arrival_errors_s)[n] is not None else np.nan for r in runs],
            dtype=float,
        )
        ax.scatter(tail, e, s=14, color=c, label=n, alpha=0.8, edgecolors="none")
    for sign in (-1.0, 1.0):
        ax.axhline(sign * flight.max_arrival_error_s, color=LIMIT_COLOUR, ls="--", lw=1.2)
    ax.axhline(0.0, color="#bbbbbb", lw=0.8)
    ax.set_xlabel("tailwind error along the routes (m/s)")
    ax.set_ylabel("arrival - planned (s; + late)")
    ax.set_title("Arrival error against the wind error")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)

    fig.suptitle(title, fontsize=12)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.96))
    return fig


def write_monte_carlo_figure(path: Path, runs: list[RunSummary], flight: FlightChecks, title: str) -> Path:
    fig = monte_carlo_figure(runs, flight, title)
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    path.parent.mkdir(parents=True, exist_ok=True)
    return PlanFolder(path.parent).write_one(path, buf.getvalue())
