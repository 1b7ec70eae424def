"""What the start and end phases cost next to the planning, and how the flown phases kept apart.

    python benchmarks/phases_bench.py [--scenarios grid_24uav grid_8uav converging_5uav] [--seed 1]
    python benchmarks/phases_bench.py --scenarios grid:8x12@8400+16000    # a generated 96-UAV launch grid
    python benchmarks/phases_bench.py --flight RUN_DIR [RUN_DIR ...]

Timing (one row per scenario, measured pair by pair in one run, so a shared machine's load falls on
both alike): the in-process planning time (`plan_scenario`, wall / CPU s), the in-process phase stage
(`mission.export.mission_problem`: holds, run-ins, end loiters and every mission file built and
checked; its parts' CPU seconds on a second line: route speeds, holds, end loiters, the skew check of
the end loiters, the files), both after a warm-up plan of plateau_3uav (the modules imported) and the
scenario's own one-off work (`planner.plan.prepare`: its terrain envelope and, where the plan uses them,
the compiled kernels loaded, as `cmpio plan` does before its planning clock; until 2026-12-25 the
kernels were not loaded first, which put their ~0.2-0.5 s into the in-process planning time and
flattered `/in-proc`); and the whole `cmpio plan
SCENARIO` process (start-up, planning, the stage, the files written) with the planning and phase times it records in
timing.json, and its ratio to that process's own planning time (issue 31's "in-process planning time":
5.6 s of planning for 238-245 s of `cmpio plan` at 24 UAVs; target at most 3), and its ratio to the
in-process planning time of the same plan (`/in-proc`: the other reading of that target).

A scenario named `grid:RxC[@S]` is generated (`grid_toml`): grid_24uav's world and launch rules with R
rows S m apart (default 1000) and C columns 800 m apart, the flight space stretched north so that the
R x C targets on the east edge stay 700 m apart (grid:6x4 is grid_24uav's layout). grid:8x12@8400 has
96 UAVs whose rows lie as far apart as their rows of targets (with rows 1 km apart, the paths to the
far targets are up to 1.8 times as long as the shortest: no common arrival time exists), but its first
two rows lie beside grid_24uav's 600 m and 900 m hills, where no room is left for their holds;
`grid:RxC@S+N` moves rows and targets N m north (grid:8x12@8400+16000: every row on flat ground).

Flights (`--flight`, a folder `cmpio run` or `cmpio fly` flew with the JSBSim engine): per pair the
smallest 3D and horizontal distance before the phase switch (80 % of T) and after it, with the phases
the two UAVs were in there, and per UAV the seconds inside each wind zone by phase (flightsim.checks).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mission.build import HOLD_SEQ, ROUTE_START_SEQ  # noqa: E402

PHASES = ("takeoff", "hold", "run-in", "route", "end loiter")


def grid_toml(rows: int, cols: int, row_spacing_m: float = 1000.0, north_m: float = 0.0) -> str:
    """grid_24uav.toml's text with an R x C launch grid (grid_toml(6, 4) is grid_24uav's layout): rows
    row_spacing_m apart around the middle of the flight space (alternate rows 150 m higher, listed first),
    columns 800 m apart from x = 0, targets on the east edge 700 m apart in row-major order; the flight
    space's y extent at least 20 km, else the targets' span plus 1.95 km each side, its x extent at least
    20 km, else 4 x the launch grid's width. `north_m` moves the rows and targets that far north and
    stretches the space with them; the hills stay where grid_24uav has them (in its 20 km square)."""
    text = (ROOT / "scenarios" / "grid_24uav.toml").read_text()
    head, tail = text[: text.index("[[uavs]]")], text[text.index("[cost]") :]
    n = rows * cols
    y_max = max(20000.0, 2 * 1950.0 + 700.0 * (n - 1)) + north_m
    head = head.replace('name = "grid_24uav"', f'name = "grid_{n}uav"')
    # East far enough that the first column's paths are at most ~1.3 times the last column's (speeds 40-60 m/s)
    x_max = max(20000.0, 4 * 800.0 * cols)
    head = head.replace("y_max_m = 20000.0", f"y_max_m = {y_max:.1f}").replace(
        "x_max_m = 20000.0", f"x_max_m = {x_max:.1f}"
    )
    y_mid, w = 0.5 * (y_max + north_m), len(str(cols))
    uavs = []
    for r in [r for r in range(rows) if r % 2 == 1] + [r for r in range(rows) if r % 2 == 0]:
        y, z = y_mid + row_spacing_m * (r - 0.5 * (rows - 1)), (550.0 if r % 2 == 1 else 400.0)
        for c in range(cols):
            target_y = y_mid + 700.0 * (r * cols + c - 0.5 * (n - 1))
            uavs.append(
                f'[[uavs]]\nname = "G{r + 1:02d}{c + 1:0{w}d}"\nprofile = "fixed_wing"\n'
                f"start_m = [{800.0 * c:.1f}, {y:.1f}, {z:.1f}]\ntarget_m = [{x_max:.1f}, {target_y:.1f}, 600.0]\n"
            )
    return head + "\n".join(uavs) + "\n" + tail


def _scenario_path(name: str, tmp: str) -> Path:
    if name.startswith("grid:"):  # grid:RxC, grid:RxC@ROW_SPACING_M or grid:RxC@ROW_SPACING_M+NORTH_M
        shape, _, spacing = name[5:].partition("@")
        spacing, _, north = spacing.partition("+")
        rows, cols = (int(v) for v in shape.split("x"))
        path = Path(tmp) / f"grid_{rows * cols}uav.toml"
        path.write_text(grid_toml(rows, cols, float(spacing or 1000.0), float(north or 0.0)))
        return path
    return ROOT / "scenarios" / f"{name}.toml"


def timing_row(name: str, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        return _timing_row(_scenario_path(name, tmp), seed)


def _timing_row(toml: Path, seed: int) -> dict:
    from mission.export import mission_problem
    from planner.files.atomic import json_bytes
    from planner.plan import plan_scenario, prepare
    from planner.world.scenario import load_scenario

    name = toml.stem
    scenario = load_scenario(toml)
    prepare(scenario)  # the one-off work `cmpio plan` does before its planning clock: envelope, kernels
    t0, c0 = time.perf_counter(), time.process_time()
    result = plan_scenario(scenario, seed=seed)
    planning, planning_cpu = time.perf_counter() - t0, time.process_time() - c0
    plan = json.loads(json_bytes(result.to_dict()))
    with tempfile.TemporaryDirectory() as tmp, _stage_timers() as parts:
        t0, c0 = time.perf_counter(), time.process_time()
        problem, _files = mission_problem(plan, Path(tmp) / "plan.json", scenario, toml)
        stage, stage_cpu = time.perf_counter() - t0, time.process_time() - c0
        t0 = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "cmpio.cli", "plan", str(toml), "--out", f"{tmp}/run", "--seed", str(seed)],
            capture_output=True,
            text=True,
            cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        whole = time.perf_counter() - t0
        written = len(list(Path(tmp, "run").glob("*.waypoints")))
        timing = json.loads(Path(tmp, "run", "timing.json").read_text())
    return {
        "scenario": name,
        "uavs": len(scenario.uavs),
        "planning_s": planning,
        "planning_cpu_s": planning_cpu,
        "phases_s": stage,
        "phases_cpu_s": stage_cpu,
        "process_planning_s": timing["planning_wall_s"],
        "process_phases_s": timing.get("phases_wall_s", float("nan")),
        "cmpio_plan_s": whole,
        "ratio": whole / timing["planning_wall_s"],
        "ratio_in_process": whole / planning,
        "feasible": result.feasible and problem is None,
        "missions": written,
        "exit": done.returncode,
        "parts_cpu_s": parts,
    }


# The parts of the phase stage timed apart (CPU seconds, all calls summed): mission.export's own names
STAGE_PARTS = {
    "route speeds": "solve_route_speed",
    "holds": "place_holds",
    "end loiters": "place_end_loiters",
    "skew check": "skew_tolerance_s",
    "files": "_files",
}


@contextlib.contextmanager
def _stage_timers():
    """{part: CPU s} filled while the block runs, by wrapping mission.export's calls of each part."""
    import mission.export as export

    parts = dict.fromkeys(STAGE_PARTS, 0.0)
    saved = {name: getattr(export, name) for name in STAGE_PARTS.values()}

    def timed(part, fn):
        def call(*args, **kwargs):
            c0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                parts[part] += time.process_time() - c0

        return call

    for part, name in STAGE_PARTS.items():
        setattr(export, name, timed(part, saved[name]))
    try:
        yield parts
    finally:
        for name, fn in saved.items():
            setattr(export, name, fn)


def _trajectory(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    cols = {k: np.array([float(r[k]) for r in rows]) for k in ("t_s", "x_m", "y_m", "z_m", "wp_seq")}
    return cols


def _phase(cols: dict, arrival_s: float | None, released: bool) -> np.ndarray:
    seq = cols["wp_seq"].astype(int)
    out = np.full(seq.shape, 3)
    if released:
        out[seq < HOLD_SEQ] = 0
        out[seq == HOLD_SEQ] = 1
        out[(seq > HOLD_SEQ) & (seq <= ROUTE_START_SEQ)] = 2
    if arrival_s is not None:
        out[cols["t_s"] >= arrival_s] = 4
    return out


def flight_report(run: Path) -> None:
    flight = json.loads((run / "flight.json").read_text())
    switch = float(flight["phase_switch_s"])
    uavs = {u["name"]: u for u in flight["uavs"]}
    tracks = {}
    for name, u in uavs.items():
        cols = _trajectory(run / f"{name}.trajectory.csv")
        tracks[name] = (cols, _phase(cols, u.get("arrival_time_s"), True))
    print(f"\n{run}: {flight['scenario']}, passed {flight['passed']}, phase switch {switch:.0f} s")
    print(f"  {'pair':<12} {'before: 3D m':>12} {'horiz m':>8} {'dz m':>6} {'phases':<22} {'after: 3D m':>11} phases")
    for a, b in itertools.combinations(tracks, 2):
        (ca, pa), (cb, pb) = tracks[a], tracks[b]
        ta, tb = ca["t_s"], cb["t_s"]
        ia = np.flatnonzero((ta >= tb[0]) & (ta <= tb[-1]))  # a's samples within b's flight, b interpolated
        ib = np.clip(np.searchsorted(tb, ta[ia]), 0, len(tb) - 1)
        xa = np.column_stack([ca["x_m"][ia], ca["y_m"][ia], ca["z_m"][ia]])
        xb = np.column_stack([np.interp(ta[ia], tb, cb[k]) for k in ("x_m", "y_m", "z_m")])
        d3 = np.linalg.norm(xa - xb, axis=1)
        dh = np.linalg.norm(xa[:, :2] - xb[:, :2], axis=1)
        early = ca["t_s"][ia] < switch
        cells = []
        for mask in (early, ~early):
            if not mask.any():
                cells.append(("-", "-", "-", ""))
                continue
            k = int(np.argmin(np.where(mask, d3, np.inf)))
            cells.append((f"{d3[k]:.0f}", f"{dh[k]:.0f}", f"{abs(xa[k, 2] - xb[k, 2]):.0f}",
                          f"{PHASES[pa[ia][k]]}/{PHASES[pb[ib][k]]}"))  # fmt: skip
        (e3, eh, ez, ep), (l3, _, _, lp) = cells
        print(f"  {a + '-' + b:<12} {e3:>12} {eh:>8} {ez:>6} {ep:<22} {l3:>11} {lp}")
    for name, u in uavs.items():
        t = u.get("time_in_wind_zones_s") or []
        print(f"  {name}: seconds inside each wind zone {t}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["grid_24uav", "grid_8uav", "converging_5uav"])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--flight", nargs="+", type=Path)
    args = ap.parse_args()
    if args.flight:
        for run in args.flight:
            flight_report(run)
        return
    # ratio: whole / the process's own planning (timing.json); /in-proc: whole / the in-process planning
    print(f"{'':<21} {'in-process, warm (wall / cpu)':>29}   {'cmpio plan process':>36}")
    print(f"{'scenario':<16} {'UAVs':>4} {'planning s':>14} {'phases s':>14}   {'planning s':>10} {'phases s':>8} "
          f"{'whole s':>8} {'ratio':>6} {'/in-proc':>8} {'feasible':>8} {'missions':>8}")  # fmt: skip
    from benchmarks.bytecode import cache_bytecode
    from planner.plan import plan_scenario
    from planner.world.scenario import load_scenario

    print(cache_bytecode(ROOT), flush=True)  # the timed `cmpio plan` reads it, as a user's does
    plan_scenario(load_scenario(ROOT / "scenarios" / "plateau_3uav.toml"), seed=args.seed)  # warm: the modules
    for name in args.scenarios:
        r = timing_row(name, args.seed)
        print(f"{r['scenario']:<16} {r['uavs']:>4} {r['planning_s']:>7.2f}/{r['planning_cpu_s']:<6.2f} "
              f"{r['phases_s']:>7.2f}/{r['phases_cpu_s']:<6.2f}   "
              f"{r['process_planning_s']:>10.2f} {r['process_phases_s']:>8.2f} {r['cmpio_plan_s']:>8.2f} "
              f"{r['ratio']:>6.2f} {r['ratio_in_process']:>8.2f} {r['feasible']!s:>8} {r['missions']:>8}",
              flush=True)  # fmt: skip
        print("    phase stage parts, cpu s: " + ", ".join(f"{k} {v:.2f}" for k, v in r["parts_cpu_s"].items()),
              flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
