"""PNG figures of a plan folder: `write_figures(DIR)` writes them into `DIR/figures/`.

- `map.png`: top-down map of the terrain (filled colour and contours), peaks, wind zones, planned
  paths (dashed) and flown paths (solid), starts and targets (the paper's Figures 5 and 7 view);
- `view3d.png`: the same scene in 3D, heights exaggerated;
- `convergence.png`: best fitness per iteration of PIO and CM-PIO per UAV (Figure 6), when
  `convergence.json` exists;
- `cooperative_fitness.png` and `coordination.png`: the cooperative fitness and the coordination
  coefficient per iteration from `plan.json` (Figures 8 and 9);
- `separation.png`: distance of every pair against the D and d thresholds, when trajectories exist;
- `flight_profile.png`: height above the terrain and airspeed over time, when trajectories exist.

Drawn with matplotlib's object API on the Agg canvas (no pyplot, no display, no global state). The
folder is read by `flightsim.replay.read_plan_folder`, so the figures and the replay agree.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch
from matplotlib.ticker import FuncFormatter, NullFormatter

from flightsim.errors import FlightError
from flightsim.plan_folder import FlownFolder, pair_separations, read_plan_folder
from planner.files.folder import PlanFolder
from planner.world.terrain import terrain_height_m

DPI = 150
KM = 1000.0
# matplotlib's "terrain" without its sea-blue bottom quarter, so that blue means wind zones only.
TERRAIN_CMAP = ListedColormap(matplotlib.colormaps["terrain"](np.linspace(0.25, 1.0, 256)), name="land")


def _rgb(folder: FlownFolder, name: str) -> tuple[float, float, float]:
    r, g, b = folder.color(name)
    return (r / 255, g / 255, b / 255)


def _plain_log_ticks(fig: Figure) -> None:
    """Log axes labelled 100, 1000, 10000: matplotlib's own log labels are mathtext, which the figures
    switch off (names are never TeX), so they came out as the raw `$\\mathdefault{10^{4}}$`."""
    for ax in fig.axes:
        for axis, scale in ((ax.yaxis, ax.get_yscale()), (ax.xaxis, ax.get_xscale())):
            if scale == "log":
                axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
                axis.set_minor_formatter(NullFormatter())


def _save(fig: Figure, path: Path) -> Path:
    _plain_log_ticks(fig)
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    # A 3D axes keeps a wide empty margin inside its box; cropping to the drawn content removes it.
    tight = any(getattr(ax, "name", "") == "3d" for ax in fig.axes)
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight" if tight else None)
    return PlanFolder(path.parent).write_one(path, buf.getvalue())


def _terrain_grid(folder: FlownFolder, cell_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sp = folder.scenario.space
    xs = np.linspace(0.0, sp.x_max_m, int(np.ceil(sp.x_max_m / cell_m)) + 1)
    ys = np.linspace(0.0, sp.y_max_m, int(np.ceil(sp.y_max_m / cell_m)) + 1)
    gx, gy = np.meshgrid(xs, ys)
    return gx, gy, terrain_height_m(folder.scenario.terrain, gx, gy)


def _title(folder: FlownFolder, what: str) -> str:
    """The figure's title, its scenario, algorithm and seed; an infeasible plan says so in every figure."""
    plan = folder.plan
    algo = plan.get("algorithm", "")
    return (
        f"{what}\n{folder.scenario.name}"
        + (f", {algo}" if algo else "")
        + (f", seed {plan['seed']}" if "seed" in plan else "")
        + ("" if plan.get("feasible", True) else " - INFEASIBLE PLAN (see plan.json's reasons)")
    )


SHOWN_PAIRS = 6  # the separation figure colours and labels this many closest pairs


def map_figure(folder: FlownFolder) -> Figure:
    """Top-down map: terrain, peaks, wind zones, planned and flown paths, starts and targets."""
    s = folder.scenario
    # The figure follows the flight space's shape (a 75 x 20 km space sat in a mostly empty square).
    aspect = s.space.y_max_m / s.space.x_max_m
    fig = Figure(figsize=(11.0, float(np.clip(8.0 * aspect, 3.6, 9.0)) + 1.2), layout="constrained")
    ax = fig.add_subplot()
    gx, gy, gz = _terrain_grid(folder, 100.0)
    filled = ax.contourf(gx / KM, gy / KM, gz, levels=16, cmap=TERRAIN_CMAP, alpha=0.9)
    lines = ax.contour(gx / KM, gy / KM, gz, levels=filled.levels[::2], colors="k", linewidths=0.4, alpha=0.5)
    ax.clabel(lines, fmt="%.0f", fontsize=7)
    fig.colorbar(filled, ax=ax, shrink=0.8, label="terrain height above base altitude (m)")
    for p in s.terrain.peaks:
        ax.plot(p.x_m / KM, p.y_m / KM, "k^", ms=7)
        ax.annotate(
            f"{p.height_m:.0f} m",
            (p.x_m / KM, p.y_m / KM),
            xytext=(5, 5),
            textcoords="offset points",
            fontsize=8,
        )
    for w in s.wind_zones:
        ax.add_patch(
            Circle(
                (w.x_m / KM, w.y_m / KM),
                w.radius_m / KM,
                facecolor=(0.2, 0.45, 1.0, 0.25),
                edgecolor=(0.1, 0.25, 0.8),
                hatch="//",
                lw=1.2,
            )
        )
    by_name = {u.name: u for u in s.uavs}
    for name, wps in folder.waypoints_m.items():
        c = _rgb(folder, name)
        if name in folder.trajectories:
            xyz = folder.trajectories[name].xyz_m
            ax.plot(xyz[:, 0] / KM, xyz[:, 1] / KM, "-", color=c, lw=2.6, alpha=0.9)
        # The plan goes on top, dashed in a darker shade, so it stays visible where the flight follows it.
        dark = tuple(0.6 * v for v in c)
        ax.plot(wps[:, 0] / KM, wps[:, 1] / KM, "--", color=dark, lw=1.2, marker=".", ms=5)
        u = by_name.get(name)
        start, target = (u.start_m, u.target_m) if u is not None else (wps[0], wps[-1])
        ax.plot(start[0] / KM, start[1] / KM, "o", color=c, mec="k", ms=8)
        ax.plot(target[0] / KM, target[1] / KM, "*", color=c, mec="k", ms=13)
    handles = [Patch(color=_rgb(folder, n), label=n) for n in folder.names]
    handles += [
        Line2D([], [], color="0.2", ls="--", marker=".", label="planned path"),
        Line2D([], [], color="0.2", ls="-", lw=2, label="flown path"),
        Line2D([], [], color="0.5", ls="", marker="o", mec="k", label="start"),
        Line2D([], [], color="0.5", ls="", marker="*", mec="k", ms=12, label="target"),
    ]
    if s.terrain.peaks:  # a raster terrain may have none
        handles.append(Line2D([], [], color="k", ls="", marker="^", label="peak"))
    if s.wind_zones:
        handles.append(
            Patch(facecolor=(0.2, 0.45, 1.0, 0.25), edgecolor=(0.1, 0.25, 0.8), hatch="//", label="wind zone")
        )
    # Outside the map: inside, it covered starts and targets on the space's edges.
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, ncols=1 + len(folder.names) // 16)
    pad_x, pad_y = 0.02 * s.space.x_max_m / KM, 0.02 * s.space.y_max_m / KM  # starts and targets sit on edges
    ax.set(
        xlim=(-pad_x, s.space.x_max_m / KM + pad_x),
        ylim=(-pad_y, s.space.y_max_m / KM + pad_y),
        xlabel="x east (km)",
        ylabel="y north (km)",
        aspect="equal",
    )
    ax.set_title(_title(folder, "Planned (dashed) and flown (solid) paths"), fontsize=10)
    return fig


def _sphere(ax, w, color) -> None:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
    ax.plot_wireframe(
        (w.x_m + w.radius_m * np.cos(u) * np.sin(v)) / KM,
        (w.y_m + w.radius_m * np.sin(u) * np.sin(v)) / KM,
        w.z_m + w.radius_m * np.cos(v),
        color=color,
        lw=0.5,
        alpha=0.6,
    )


def view3d_figure(folder: FlownFolder) -> Figure:
    """3D view; paths are drawn after the surface with computed z-order off, so they stay visible."""
    s = folder.scenario
    fig = Figure(figsize=(10.0, 7.5), layout="constrained")
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    gx, gy, gz = _terrain_grid(folder, 250.0)
    ax.plot_surface(
        gx / KM,
        gy / KM,
        gz,
        cmap=TERRAIN_CMAP,
        alpha=0.55,
        linewidth=0,
        antialiased=True,
        rcount=gz.shape[0],
        ccount=gz.shape[1],
        zorder=1,
    )
    for w in s.wind_zones:
        _sphere(ax, w, (0.1, 0.3, 0.9))
    for name, wps in folder.waypoints_m.items():
        c = _rgb(folder, name)
        # The flown track lies on the plan: it is drawn wide and pale underneath, the plan dark, thin
        # and dashed on top with its waypoints (drawn the other way round the plan could not be seen).
        dark = tuple(0.55 * v for v in c)
        if name in folder.trajectories:
            xyz = folder.trajectories[name].xyz_m
            ax.plot(xyz[:, 0] / KM, xyz[:, 1] / KM, xyz[:, 2], "-", color=c, lw=3.2, alpha=0.55, zorder=5, label=name)
        else:
            ax.plot([], [], "-", color=c, lw=3.2, alpha=0.55, label=name)
        ax.plot(wps[:, 0] / KM, wps[:, 1] / KM, wps[:, 2], ls=(0, (4, 2)), color=dark, lw=1.1, zorder=6)
        ax.scatter(wps[1:-1, 0] / KM, wps[1:-1, 1] / KM, wps[1:-1, 2], color=dark, s=9, zorder=6, depthshade=False)
        ax.scatter(
            *(np.array([wps[0, :2] / KM, wps[-1, :2] / KM]).T),
            [wps[0, 2], wps[-1, 2]],
            color=c,
            edgecolor="k",
            s=40,
            zorder=7,
            depthshade=False,
        )
    z_top = max(float(gz.max()), max(float(w[:, 2].max()) for w in folder.waypoints_m.values()))
    ax.set(
        xlim=(0, s.space.x_max_m / KM),
        ylim=(0, s.space.y_max_m / KM),
        zlim=(min(0.0, float(gz.min())), z_top),
        xlabel="x east (km)",
        ylabel="y north (km)",
        zlabel="z (m)",
    )
    ax.set_box_aspect((1.0, s.space.y_max_m / s.space.x_max_m, 0.35))
    ax.view_init(elev=28, azim=-115)
    _legend(fig, ax, len(folder.names), loc="upper left")
    ax.set_title(
        _title(folder, "3D view (heights exaggerated): planned dark dashed with its waypoints, flown wide"),
        fontsize=10,
    )
    return fig


def _iterations_axes(folder: FlownFolder, ax) -> None:
    """Mark the switch from the map-and-compass to the landmark operator."""
    n1 = folder.scenario.algorithm.map_compass_iterations
    ax.axvline(n1, color="0.5", ls=":", lw=1)
    ax.annotate(
        "landmark operator",
        (n1, 1.0),
        xycoords=("data", "axes fraction"),
        xytext=(4, -12),
        textcoords="offset points",
        fontsize=7,
        color="0.35",
    )
    ax.grid(alpha=0.3)
    ax.set_xlabel("iteration")


def _log_if_wide(ax, curves: list[np.ndarray], label: str) -> None:
    """Log y axis when positive values span more than 30x (early penalised, infeasible iterations
    would otherwise flatten the converged part into a line on the x axis)."""
    values = np.concatenate([c[np.isfinite(c)] for c in curves]) if curves else np.empty(0)
    wide = values.size > 0 and values.min() > 0 and values.max() / values.min() > 30.0
    if wide:
        ax.set_yscale("log")
    ax.set_ylabel(f"{label} (log scale)" if wide else label)


def convergence_figure(folder: FlownFolder) -> Figure | None:
    """Figure 6: best fitness per iteration, PIO against CM-PIO, one panel per UAV."""
    uavs = (folder.convergence or {}).get("uavs")
    if not isinstance(uavs, dict) or not uavs:
        return None
    names = [n for n in folder.names if n in uavs] + [n for n in uavs if n not in folder.names]
    fig = Figure(figsize=(4.0 * len(names), 3.6), layout="constrained")
    axes = fig.subplots(1, len(names), squeeze=False)[0]
    for k, (ax, name) in enumerate(zip(axes, names, strict=True)):
        curves = uavs[name] if isinstance(uavs[name], dict) else {}
        drawn = []
        for key, style, label in (("pio", "--", "PIO"), ("cm-pio", "-", "CM-PIO")):
            y = np.asarray(curves.get(key, []), dtype=float)
            if y.size:
                ax.plot(
                    np.arange(y.size),
                    y,
                    style,
                    lw=1.6,
                    label=label,
                    color="0.35" if key == "pio" else "tab:red",
                )
                drawn.append(y)
        _iterations_axes(folder, ax)
        _log_if_wide(ax, drawn, "best fitness" if k == 0 else "")
        ax.set_title(name, fontsize=10)
        ax.legend(fontsize=8)
    fig.suptitle("Best fitness per iteration: PIO vs CM-PIO (paper Fig. 6)", fontsize=11)
    return fig


def _per_uav_curve_figure(folder: FlownFolder, key: str, ylabel: str, title: str, log_ok: bool) -> Figure | None:
    curves = {u.get("name"): u.get(key) for u in folder.plan.get("uavs", []) if isinstance(u, dict)}
    curves = {n: np.asarray(v, dtype=float) for n, v in curves.items() if isinstance(v, list) and v}
    if not curves:
        return None
    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for name, y in curves.items():
        color = _rgb(folder, name) if name in folder.names else None
        ax.plot(np.arange(y.size), y, lw=1.8, color=color, label=name)
    _iterations_axes(folder, ax)
    if log_ok:
        _log_if_wide(ax, list(curves.values()), ylabel)
    else:
        ax.set_ylabel(ylabel)
    _legend(fig, ax, len(curves))
    ax.set_title(_title(folder, title), fontsize=10)
    return fig


def separation_figure(folder: FlownFolder) -> Figure | None:
    """Distance of every pair over time against D (early phase) and d (late phase)."""
    seps = pair_separations(folder)
    if not seps:
        return None
    c = folder.scenario.cooperation
    t_end = max(float(s.t_s[-1]) for s in seps)
    # From the first sample: with holds the flight starts before the route clock's 0, and a pair's
    # closest approach can be there (its marker fell outside an axis that began at 0).
    t_start = min(0.0, min(float(s.t_s[0]) for s in seps))
    t_switch = min(folder.phase_switch_s, t_end)
    fig = Figure(figsize=(8.5, 4.5), layout="constrained")
    ax = fig.add_subplot()
    palette = ("tab:purple", "tab:green", "tab:pink", "tab:brown", "tab:cyan", "tab:olive")
    # With many UAVs (28 pairs at 8) every pair is drawn thin and grey and only the SHOWN closest pairs
    # get a colour, a label and their minimum marked: a legend of every pair ran off the image.
    closest = sorted(range(len(seps)), key=lambda k: float(np.min(seps[k].distance_m)))[:SHOWN_PAIRS]
    if len(seps) > SHOWN_PAIRS:
        for k, sep in enumerate(seps):
            if k not in closest:
                ax.plot(sep.t_s, sep.distance_m, color="0.7", lw=0.7, alpha=0.8)
        ax.plot([], [], color="0.7", lw=0.7, label=f"the other {len(seps) - SHOWN_PAIRS} pairs")
    for rank, k in enumerate(sorted(closest)):
        sep = seps[k]
        color = palette[rank % len(palette)]
        ax.plot(sep.t_s, sep.distance_m, color=color, lw=1.6, label=sep.label)
        i = int(np.argmin(sep.distance_m))
        ax.plot(sep.t_s[i], sep.distance_m[i], "o", color=color, ms=5)
        ax.annotate(
            f"min {sep.distance_m[i]:.0f} m",
            (sep.t_s[i], sep.distance_m[i]),
            xytext=(-10, 8 + 11 * rank),
            textcoords="offset points",
            fontsize=7,
            color=color,
            ha="right",
        )
    ax.axvspan(t_switch, t_end, color="0.85", alpha=0.6, lw=0)
    D, d = c.early_separation_m, c.late_separation_m
    ax.plot([t_start, t_switch], [D, D], "k--", lw=1.3, label=f"D = {D:g} m (early phase)")
    if t_start < 0:
        ax.axvline(0.0, color="0.4", lw=0.8, ls="-.")
        ax.annotate(
            "route start",
            (0.0, 0.0),
            xycoords=("data", "axes fraction"),
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=8,
            color="0.3",
        )
    ax.plot([t_switch, t_end], [d, d], "k:", lw=1.5, label=f"d = {d:g} m (late phase)")
    ax.annotate(
        "late phase",
        (t_switch, 1.0),
        xycoords=("data", "axes fraction"),
        xytext=(4, -12),
        textcoords="offset points",
        fontsize=8,
        color="0.3",
    )
    ax.set_yscale("log")
    ax.set(xlim=(t_start, t_end), xlabel="time on the route clock (s)", ylabel="separation (m, log scale)")
    ax.grid(alpha=0.3, which="both")
    if len(seps) > SHOWN_PAIRS:
        fig.legend(fontsize=8, loc="outside right upper", title=f"closest {SHOWN_PAIRS} pairs", title_fontsize=8)
    else:
        ax.legend(fontsize=8, loc="best")
    ax.set_title(_title(folder, "Pairwise separation of the flown paths"), fontsize=10)
    return fig


LEGEND_INSIDE_MAX = 8  # more UAVs than this: the legend goes beside the axes, in columns of 20


def _legend(fig: Figure, ax, n_uav: int, **inside) -> None:
    """The axes' legend inside it for a few UAVs, else beside the figure (24 entries inside collapsed
    the flight profile's axes to strips)."""
    if n_uav <= LEGEND_INSIDE_MAX:
        ax.legend(fontsize=8, **inside)
    else:
        handles, labels = ax.get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside right upper", fontsize=7, ncols=1 + (len(labels) - 1) // 20)


def flight_profile_figure(folder: FlownFolder) -> Figure | None:
    """Height above the terrain (against the minimum clearance) and airspeed over time."""
    if not folder.trajectories:
        return None
    fig = Figure(figsize=(8.5, 5.5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for name, tr in folder.trajectories.items():
        c = _rgb(folder, name)
        top.plot(tr.t_s, tr.cols["height_above_terrain_m"], color=c, lw=1.4, label=name)
        bottom.plot(tr.t_s, tr.cols["airspeed_mps"], color=c, lw=1.4, label=name)
    clearance = folder.scenario.flight.min_clearance_m
    top.axhline(clearance, color="k", ls="--", lw=1, label=f"flight check: min clearance {clearance:g} m")
    planned = sorted({u.profile.min_clearance_m for u in folder.scenario.uavs})
    for value in planned:  # what the planner kept (the profile's), above the flight check's floor
        top.axhline(value, color="0.3", ls=":", lw=1.2, label=f"planning clearance {value:g} m (profile)")
    top.set_ylabel("height above terrain (m)")
    bottom.set(ylabel="airspeed (m/s)", xlabel="time on the route clock (s)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    _legend(fig, top, len(folder.trajectories), loc="best")
    top.set_title(_title(folder, "Flight profile"), fontsize=10)
    return fig


def write_figures(plan_dir: Path | FlownFolder) -> list[Path]:
    """Write every figure the folder's files allow into `plan_dir/figures/`; return their paths.
    `plan_dir`: the folder, or the FlownFolder already read from it."""
    folder = plan_dir if isinstance(plan_dir, FlownFolder) else read_plan_folder(Path(plan_dir))
    out_dir = folder.out_dir / "figures"
    if out_dir.is_symlink():  # a link planted there would take the figures outside the folder
        raise FlightError(f"{out_dir}: is a symbolic link; remove it (the figures go into a real folder)")
    try:
        out_dir.mkdir(exist_ok=True)
    except OSError as err:
        raise FlightError(f"{out_dir}: cannot create ({err.strerror})") from None
    makers = {
        "map.png": lambda: map_figure(folder),
        "view3d.png": lambda: view3d_figure(folder),
        "convergence.png": lambda: convergence_figure(folder),
        "cooperative_fitness.png": lambda: _per_uav_curve_figure(
            folder,
            "best_objective_per_iteration",
            "objective (fitness + penalties)",
            "Cooperative fitness of the best path per iteration (paper Fig. 8)",
            log_ok=True,
        ),
        "coordination.png": lambda: _per_uav_curve_figure(
            folder,
            "coordination_per_iteration",
            "f_co = f_space (m) + f_time (UAVs/s)",
            "Coordination coefficient per iteration (paper Fig. 9)",
            log_ok=False,
        ),
        "separation.png": lambda: separation_figure(folder),
        "flight_profile.png": lambda: flight_profile_figure(folder),
    }
    written = []
    # Names and labels are plain text: a '$' in a scenario or UAV name is not TeX (mathtext raised
    # ParseSyntaxException on `a $\frac{x}$ b`).
    with matplotlib.rc_context({"text.parse_math": False}):
        for filename, make in makers.items():
            fig = make()
            if fig is None:
                continue
            try:
                written.append(_save(fig, out_dir / filename))
            except OSError as err:
                raise FlightError(f"{out_dir / filename}: cannot write ({err.strerror})") from None
    return written
