"""The `cmpio` command line: thin commands over the library functions.

Exit statuses: 0 success; 1 an unexpected error (one line; `cmpio --debug ...` shows the traceback);
2 bad input (scenario, mission file, option, folder); 3 no feasible plan; 4 a flight check failed.
Domain errors print one line `cmpio: error: ...`, never a traceback.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import sys
import tempfile
import time
from pathlib import Path

import click

from flightsim.errors import FlightError
from mission.items import MissionError
from planner.atomic import json_bytes, write_json_atomic, write_many_atomic
from planner.optimizer import DEFAULT_PLANNER, PLANNERS
from planner.run_manifest import record_step, step_outputs
from planner.scenario import ScenarioError, load_scenario

EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3
EXIT_FLIGHT_FAILED = 4
EXIT_INTERNAL = 1


class CliError(Exception):
    """A problem with the command's input, reported as one line with exit status 2."""


def _fail(message: str, status: int = EXIT_BAD_INPUT) -> None:
    click.echo(f"cmpio: error: {message}", err=True)
    sys.exit(status)


def _out_dir(path: Path) -> Path:
    if path.exists() and not path.is_dir():
        raise CliError(f"{path}: exists and is not a folder; choose another --out")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CliError(f"{path}: cannot create the output folder ({err.strerror})") from None
    try:  # created exclusively under a fresh name: a link planted in the folder is never followed
        fd, probe = tempfile.mkstemp(prefix=".cmpio-write-test.", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise CliError(f"{path}: output folder is not writable ({err.strerror})") from None
    _lock(path)
    return path


_LOCKED: dict[Path, int] = {}  # folder -> its lock's descriptor, held until the process ends (`run` locks
# --out, then reads it as a plan folder: a second flock from this process on the same file would fail)
LOCK_NAME = ".cmpio.lock"


def _lock(folder: Path) -> None:
    """One cmpio command per folder at a time: an exclusive lock on `folder/.cmpio.lock`, held until the
    command ends (the kernel drops it when the process dies, kill -9 included). A second command fails
    at once and names the holder."""
    lock = folder / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    except OSError as err:
        raise CliError(f"{lock}: cannot open the folder's lock ({err.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 300, 0).decode("utf-8", "replace").strip() or "another cmpio command"
        os.close(fd)
        raise CliError(f"{folder}: in use by {holder}; wait for it to finish or choose another folder") from None
    # Holding the lock, no other cmpio writes here: temporary files left by a killed command (kill -9
    # between staging and renaming) are removed.
    for stale in [*folder.glob(".*.tmp"), *folder.glob("figures/.*.tmp"), *folder.glob(".cmpio-write-test.*")]:
        if stale.is_file() and not stale.is_symlink():
            stale.unlink(missing_ok=True)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"pid {os.getpid()} (cmpio {' '.join(sys.argv[1:])[:200]})\n".encode(), 0)
    _LOCKED[folder.resolve()] = fd


def _plan_dir(path: Path) -> Path:
    if not path.is_dir():
        raise CliError(f"{path}: no such plan folder (run `cmpio plan SCENARIO --out {path}` first)")
    for name in ("plan.json", "scenario.toml"):
        if not (path / name).is_file():
            raise CliError(
                f"{path}: not a plan folder, {name} is missing (run `cmpio plan SCENARIO --out {path}` first)"
            )
    if path.resolve() not in _LOCKED:
        _lock(path)
    return path


def _progress(desc: str):
    """A tqdm bar on a terminal (tqdm hides itself when stderr is not a TTY)."""
    from tqdm import tqdm

    bar = tqdm(total=None, desc=desc, unit="it", leave=False, disable=None, file=sys.stderr)

    def callback(i: int, total: int) -> None:
        if bar.total != total:
            bar.total = total
        bar.n = i
        bar.refresh()

    return bar, callback


# ---------------------------------------------------------------------------- steps

PLAN_FILES = ("scenario.toml", "plan.json")


def _record(out: Path, step: str, outputs, inputs) -> None:
    """Note in OUT/manifest.json what `step` wrote from what, and say which outputs of an older run
    that no longer belong were removed (planner/run_manifest.py)."""
    removed = record_step(out, step, outputs, inputs, warn=lambda text: click.echo(f"  warning: {text}", err=True))
    if removed:
        shown = ", ".join(removed[:6]) + (f" and {len(removed) - 6} more" if len(removed) > 6 else "")
        click.echo(f"  removed {len(removed)} outputs of an older run that no longer belong here: {shown}")


def _mission_inputs(out: Path) -> list[str]:
    """What a flight is made from: the plan and the missions of its UAVs."""
    from flightsim.plan_inputs import INPUT_SUFFIXES
    from planner.plan_file import read_plan_file

    missions = step_outputs(out, "mission")
    if not missions:  # a folder from before manifests: the mission files of the plan's UAVs
        names = [u["name"] for u in read_plan_file(out / "plan.json", FlightError)["uavs"]]
        missions = [f"{n}{s}" for n in names for s in INPUT_SUFFIXES]
    return [*PLAN_FILES, *missions]


def record_flight(out: Path, written) -> None:
    _record(out, "flight", written, _mission_inputs(out))


def record_replay(out: Path, written) -> None:
    _record(out, "replay", written, [*PLAN_FILES, "flight.json", "convergence.json", "monte_carlo_tracks.parquet"])


def do_plan(scenario_path: Path, out: Path, seed: int, algorithm: str, independent: bool, force: bool = False) -> dict:
    """Plan and write scenario.toml, plan.json and timing.json into out. Returns plan.json's content."""
    from planner.dem import scenario_folder_files
    from planner.plan import plan_scenario
    from planner.resources import check_plan_resources

    scenario = load_scenario(scenario_path)
    check_plan_resources(scenario, str(scenario_path), force)  # before the folder is touched
    out = _out_dir(out)
    bar, callback = _progress(f"planning {scenario.name} ({algorithm})")
    t0 = time.perf_counter()
    try:
        result = plan_scenario(scenario, algorithm=algorithm, seed=seed, cooperative=not independent, callback=callback)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    plan = result.to_dict()
    inputs = scenario_folder_files(scenario_path, scenario.terrain.dem)  # scenario.toml (+ its raster)
    scenario_bytes = dict(inputs)["scenario.toml"]
    plan["scenario_file"] = scenario_path.name
    plan["scenario_sha256"] = hashlib.sha256(scenario_bytes).hexdigest()  # the scenario.toml beside it
    timing = {"planning_wall_s": round(wall, 3), "evaluations_per_s": round(result.evaluations / wall, 1)}
    # One batch: all three staged before any is renamed (a full disk leaves the old ones), plan.json last.
    write_many_atomic(
        [
            *((out / name, data) for name, data in inputs),
            (out / "timing.json", json_bytes(timing)),
            (out / "plan.json", json_bytes(plan)),
        ]
    )
    _record(out, "plan", [*PLAN_FILES, "timing.json", *(n for n, _ in inputs if n != "scenario.toml")], [])
    return plan


def _print_plan(plan: dict, out: Path) -> None:
    click.echo(
        f"plan {plan['scenario']} ({plan['algorithm']}, {plan['mode']}, seed {plan['seed']}): "
        f"{'feasible' if plan['feasible'] else 'INFEASIBLE'}"
        + (f", common arrival T = {plan['arrival_time_s']:.1f} s" if plan["arrival_time_s"] else "")
    )
    click.echo(f"  {'UAV':<8} {'length km':>9} {'speed m/s':>9} {'window s':>17} {'fitness':>10} feasible")
    for u in plan["uavs"]:
        w = u["window_s"]
        click.echo(
            f"  {u['name']:<8} {u['length_m'] / 1000:>9.3f} {u['speed_mps']:>9.2f} "
            f"{w[0]:>8.1f}-{w[1]:<8.1f} {u['fitness']:>10.1f} {'yes' if u['feasible'] else 'NO'}"
        )
    for r in plan["reasons"]:
        click.echo(f"  reason: {r}")
    click.echo(f"  written: {out / 'plan.json'}")


def do_missions(
    plan_dir: Path,
    alt_frame: str,
    firmware: str,
    allow_infeasible: bool,
    start_time: str | None = None,
    onboard: bool = False,
) -> list[Path]:
    from mission.export import export_missions
    from mission.reader import read_schedule

    if onboard and firmware != "ardupilot":
        raise CliError(f"--onboard: the on-board script is ArduPlane Lua; --firmware {firmware} has no scripting")
    files = export_missions(
        plan_dir, alt_frame=alt_frame, firmware=firmware, allow_infeasible=allow_infeasible, start_time_utc=start_time
    )
    if onboard:
        # The script is made from the files just written (mission items, schedules, .parm); its own
        # files go in a second all-or-nothing write (mission.export writes its batch itself).
        from flightsim.groundstation.onboard import onboard_files

        try:
            extra = onboard_files(plan_dir)
            written = write_many_atomic(extra)
        except OSError as err:
            raise FlightError(
                f"{err.filename or plan_dir}: cannot write ({err.strerror}); the mission files were written, "
                "no on-board script"
            ) from None
        files = [*files, *(p for p in written if p.suffix == ".lua")]
    _record(plan_dir, "mission", files, PLAN_FILES)
    schedules = [read_schedule(f) for f in files if f.name.endswith(".schedule.json")]
    names = {sched["name"] for sched in schedules}
    seen: set[str] = set()  # a pair's warning is in both schedules and starts with a name: printed once
    for sched in schedules:
        name = sched["name"]
        for w in sched.get("warnings", []):
            about_pair = any(w.startswith(f"{n} ") for n in names)
            line = w if about_pair else f"{name}: {w}"
            if line not in seen:
                seen.add(line)
                click.echo(f"  warning: {line}", err=True)
    return files


# ---------------------------------------------------------------------------- commands

ALT_FRAMES = click.Choice(["relative", "amsl", "terrain"])
FIRMWARES = click.Choice(["ardupilot", "px4"])
ALGORITHMS = click.Choice(list(PLANNERS))

# Options shared by several commands.
SCENARIO_ARG = click.argument("scenario", type=click.Path(path_type=Path))
OUT_OPT = click.option("--out", "out", required=True, type=click.Path(path_type=Path), help="Output folder.")
SEED_PLAN_OPT = click.option(
    "--seed",
    default=1,
    show_default=True,
    type=click.IntRange(0, 2**32 - 1),
    help="Seed of the planner's random generator: the same seed gives the same plan, byte for byte.",
)
ALGORITHM_OPT = click.option(
    "--algorithm",
    default=DEFAULT_PLANNER,
    show_default=True,
    type=ALGORITHMS,
    help="Planner. route+cma (default): a grid route per UAV refined by CMA-ES, the shortest feasible sets "
    "in the README's benchmarks; cm-pio: the paper's Cauchy mutant PIO; pio: plain PIO; route+cm-pio, "
    "route+pio: those seeded by the route; cma: CMA-ES from a random start.",
)
ALLOW_INFEASIBLE_OPT = click.option(
    "--allow-infeasible", is_flag=True, help="Write mission files even for an infeasible plan."
)
ALT_FRAME_OPT = click.option(
    "--alt-frame",
    default="relative",
    show_default=True,
    type=ALT_FRAMES,
    help="Mission altitudes above home (MAV_FRAME_GLOBAL_RELATIVE_ALT), above mean sea level (MAV_FRAME_GLOBAL) "
    "or above the scenario's terrain (MAV_FRAME_GLOBAL_TERRAIN_ALT: the vehicle needs terrain data; cmpio's "
    "simulators do not fly these).",
)
FIRMWARE_OPT = click.option(
    "--firmware",
    default="ardupilot",
    show_default=True,
    type=FIRMWARES,
    help="Autopilot the missions are written for (the items and .parm differ).",
)
INDEPENDENT_OPT = click.option("--independent", is_flag=True, help="Plan each UAV on its own (no cooperation).")
RUNS_OPT = click.option(
    "--runs",
    default=1,
    show_default=True,
    type=click.IntRange(1, 1000),
    help="Flights: run 0 nominal, the others Monte Carlo with a drawn forecast error, zone wind "
    "scale and turbulence (DIR/monte_carlo.csv, DIR/figures/monte_carlo.png).",
)
KEEP_SCHEDULE_OPT = click.option(
    "--keep-schedule",
    is_flag=True,
    help="The ground station trims each UAV's airspeed in flight to hold its schedule, "
    "in either engine and every run (default: the mission files alone).",
)
SCHEDULER_OPT = click.option(
    "--scheduler",
    default=None,
    metavar="ADDRESS",
    help="Fly the Monte Carlo runs on the Dask cluster whose scheduler is at ADDRESS "
    "(tcp://host:8786; default: $CMPIO_SCHEDULER, else a local pool of 2 "
    "processes). Same seed, same results on either.",
)
AIRCRAFT_OPT = click.option("--aircraft", default=None, help="JSBSim aircraft for every UAV (default: the profile's).")
PLAN_DIR_ARG = click.argument("plan_dir", type=click.Path(path_type=Path))
START_TIME_OPT = click.option(
    "--start-time",
    "start_time",
    default=None,
    help="Common route start, ISO 8601 UTC (e.g. 2030-05-01T06:30:00Z), written into "
    "every schedule; must be in the future. Default: none (relative times).",
)
FORCE_OPT = click.option(
    "--force",
    is_flag=True,
    help="Plan even where the resource estimate says it needs more than half of this machine's "
    "memory or more than 2 hours.",
)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cmpio")
@click.option("--debug", is_flag=True, help="Show the Python traceback of an unexpected error.")
def cli(debug: bool) -> None:
    """Plan cooperative multi-UAV missions with CM-PIO, export them as MAVLink missions and prove
    them in JSBSim flight."""


@cli.command()
@SCENARIO_ARG
@OUT_OPT
@SEED_PLAN_OPT
@ALGORITHM_OPT
@INDEPENDENT_OPT
@ALLOW_INFEASIBLE_OPT
@ALT_FRAME_OPT
@FIRMWARE_OPT
@START_TIME_OPT
@FORCE_OPT
@click.option(
    "--convergence",
    is_flag=True,
    help="Also plan every UAV alone with PIO and with CM-PIO (two more planning runs) into "
    "OUT/convergence.json, for the replay's convergence.png (paper Fig. 6); `cmpio run` always does.",
)
def plan(
    scenario, out, seed, algorithm, independent, allow_infeasible, alt_frame, firmware, start_time, force, convergence
) -> None:
    """Plan SCENARIO into OUT/plan.json and, when feasible, write the mission files."""
    p = do_plan(scenario, out, seed, algorithm, independent, force)
    _print_plan(p, out)
    if convergence:
        click.echo(f"  convergence: {write_convergence(scenario, out, seed)}")
    if p["feasible"] or allow_infeasible:
        files = do_missions(out, alt_frame, firmware, allow_infeasible, start_time)
        click.echo(f"  missions: {len(files)} files in {out}")
    if not p["feasible"]:
        if not allow_infeasible:
            click.echo("  no mission files written (pass --allow-infeasible to write them anyway)")
        sys.exit(EXIT_INFEASIBLE)


@cli.command()
@PLAN_DIR_ARG
@ALT_FRAME_OPT
@FIRMWARE_OPT
@ALLOW_INFEASIBLE_OPT
@START_TIME_OPT
@click.option(
    "--onboard",
    is_flag=True,
    help="Also write <UAV>.lua, the on-board script that releases each UAV at its gate at the common "
    "start time and keeps its schedule without a ground station, and add its scripting parameters to "
    "<UAV>.parm (ArduPlane; docs/howto/onboard-timing.md). The start is set after the pre-flight as "
    "CMT_WEEK/CMT_TOW.",
)
def mission(plan_dir, alt_frame, firmware, allow_infeasible, start_time, onboard) -> None:
    """Regenerate the mission files of PLAN_DIR from its plan.json."""
    files = do_missions(_plan_dir(plan_dir), alt_frame, firmware, allow_infeasible, start_time, onboard)
    for f in files:
        click.echo(str(f))


@cli.command()
@PLAN_DIR_ARG
@AIRCRAFT_OPT
@click.option(
    "--wind-scale",
    default=1.0,
    show_default=True,
    type=click.FloatRange(0.0, 5.0),
    help="Scale of the wind zones' winds in the nominal flight (the forecast wind is flown as it is).",
)
@RUNS_OPT
@click.option(
    "--seed",
    default=0,
    show_default=True,
    type=click.IntRange(0, 2**32 - 1),
    help="Seed of the flights' draws (turbulence, hold phases, Monte Carlo forecast errors); not the planner's seed.",
)
@click.option(
    "--engine",
    default="jsbsim",
    show_default=True,
    type=click.Choice(["jsbsim", "ardupilot"]),
    help="Flight engine: our JSBSim model and autopilot, or the real ArduPlane flight code (SITL).",
)
@click.option(
    "--ardupilot",
    "ardupilot",
    default=None,
    type=click.Path(path_type=Path),
    help="ArduPlane SITL binary for --engine ardupilot (default: $CMPIO_ARDUPLANE).",
)
@click.option(
    "--speedup",
    default=None,
    type=click.IntRange(1, 200),
    help="SITL simulation speed-up over the wall clock (default: 60 / number of UAVs, 5-20).",
)
@click.option(
    "--sitl-terrain",
    is_flag=True,
    help="--engine ardupilot: serve the scenario's terrain to the vehicles (TERRAIN_DATA), which SITL "
    "then takes as its ground (default: SITL's ground is flat at each home's altitude). Experimental: "
    "see the README.",
)
@KEEP_SCHEDULE_OPT
@click.option("--force", is_flag=True, help="Fly a Monte Carlo even where its estimate is over 6 hours.")
@SCHEDULER_OPT
def fly(
    plan_dir,
    aircraft,
    wind_scale,
    runs,
    seed,
    engine,
    ardupilot,
    speedup,
    sitl_terrain,
    keep_schedule,
    force,
    scheduler,
) -> None:
    """Fly every mission of PLAN_DIR and check separation, arrival, spread, clearance and wind zones."""
    if sitl_terrain and engine != "ardupilot":
        raise CliError("--sitl-terrain is for --engine ardupilot (JSBSim flies over the scenario's terrain)")
    d = _plan_dir(plan_dir)
    if engine == "ardupilot":
        from flightsim.ardupilot.engine import find_binary, fly_sitl

        if runs != 1 or wind_scale != 1.0 or aircraft is not None or scheduler is not None:
            raise CliError(
                "--engine ardupilot flies the nominal case once with ArduPlane's own airframe; "
                "--runs, --wind-scale, --aircraft and --scheduler are for the JSBSim engine"
            )
        report = fly_sitl(
            d,
            find_binary(ardupilot),
            speedup=speedup,
            progress=True,
            keep_schedule=keep_schedule,
            serve_terrain=sitl_terrain,
        )
    else:
        from flightsim.jsbsim_engine import fly_plan_dir

        report = fly_plan_dir(
            d,
            aircraft=aircraft,
            wind_scale=wind_scale,
            runs=runs,
            seed=seed,
            progress=True,
            keep_schedule=keep_schedule,
            force=force,
            scheduler=scheduler,
        )
    record_flight(d, report.written)
    click.echo(report.table())
    if not report.passed:
        sys.exit(EXIT_FLIGHT_FAILED)


def _monte_carlo_choice(ctx, param, value: str) -> str | int:
    v = value.strip().lower()
    if v in ("all", "none"):
        return v
    if v.isdigit() and len(v) <= 4:
        return int(v)
    raise click.BadParameter(f"{value!r}: allowed all, none or a run number 0..999")


@cli.command()
@PLAN_DIR_ARG
@click.option(
    "--monte-carlo",
    "monte_carlo",
    default="all",
    show_default=True,
    metavar="all|none|K",
    callback=_monte_carlo_choice,
    help="After `cmpio fly --runs N`: draw every run's tracks faintly (all), also run K brightly with "
    "its own markers on the timeline (a run number), or none.",
)
def replay(plan_dir, monte_carlo) -> None:
    """Write PLAN_DIR/replay.rrd (open it with `rerun PLAN_DIR/replay.rrd`) and the figures."""
    from flightsim.figures import write_figures
    from flightsim.map_export import write_map_exports
    from flightsim.plan_folder import read_plan_folder
    from flightsim.replay import write_replay

    d = _plan_dir(plan_dir)
    folder = read_plan_folder(d)  # read once for the replay and the figures
    if folder.stale_flight is not None:
        click.echo(f"  warning: {folder.stale_flight}", err=True)
    rrd = write_replay(folder, monte_carlo, warn=lambda text: click.echo(f"  warning: {text}", err=True))
    figures = write_figures(folder)
    maps = write_map_exports(folder)
    record_replay(d, [rrd, *figures, *maps])
    for f in [rrd, *figures, *maps]:
        click.echo(str(f))
    if folder.convergence is None:
        click.echo(
            "  (no convergence.png: it needs DIR/convergence.json, which `cmpio run` and "
            "`cmpio plan --convergence` write)"
        )


def write_convergence(scenario_path: Path, out: Path, seed: int) -> Path:
    """PIO and CM-PIO best fitness per iteration, each UAV planned on its own (Figure 6)."""
    from planner.convergence import convergence_curves

    path = write_json_atomic(out / "convergence.json", convergence_curves(load_scenario(scenario_path), seed))
    _record(out, "convergence", [path], PLAN_FILES)
    return path


@cli.command()
@SCENARIO_ARG
@OUT_OPT
@SEED_PLAN_OPT
@ALGORITHM_OPT
@INDEPENDENT_OPT
@AIRCRAFT_OPT
@ALT_FRAME_OPT
@FIRMWARE_OPT
@RUNS_OPT
@KEEP_SCHEDULE_OPT
@SCHEDULER_OPT
@FORCE_OPT
def run(
    scenario, out, seed, algorithm, independent, aircraft, alt_frame, firmware, runs, keep_schedule, scheduler, force
) -> None:
    """Plan, write missions, fly them, and write the replay and figures, in one go."""
    from flightsim.figures import write_figures
    from flightsim.jsbsim_engine import fly_plan_dir
    from flightsim.map_export import write_map_exports
    from flightsim.plan_folder import read_plan_folder
    from flightsim.replay import write_replay

    load_scenario(scenario)  # a bad scenario is its one-line error before the first step is announced
    click.echo(f"[1/5] planning {scenario} ...")
    p = do_plan(scenario, out, seed, algorithm, independent=independent, force=force)
    _print_plan(p, out)
    if not p["feasible"]:
        click.echo("stopping: the plan is infeasible (see the reasons above); no missions written")
        sys.exit(EXIT_INFEASIBLE)
    click.echo("[2/5] writing missions ...")
    missions = do_missions(out, alt_frame, firmware, allow_infeasible=False)
    click.echo("[3/5] flying the missions in JSBSim ...")
    report = fly_plan_dir(
        out, aircraft=aircraft, progress=True, runs=runs, keep_schedule=keep_schedule, scheduler=scheduler, force=force
    )
    record_flight(out, report.written)
    click.echo("[4/5] convergence of PIO and CM-PIO (independent, for the figures) ...")
    write_convergence(scenario, out, seed)
    click.echo("[5/5] replay and figures ...")
    folder = read_plan_folder(out)
    rrd = write_replay(folder)
    figures = write_figures(folder)
    maps = write_map_exports(folder)
    record_replay(out, [rrd, *figures, *maps])
    click.echo("")
    click.echo(_summary(p, report))
    click.echo("")
    if report.monte_carlo and report.flight_checks is not None:
        from flightsim.monte_carlo import table_lines

        for line in table_lines(report.monte_carlo, report.flight_checks, keep_schedule):
            click.echo(line)
        click.echo("")
    click.echo("outputs:")
    click.echo(f"  plan:      {out / 'plan.json'}")
    for label, suffix in (
        ("missions", ".waypoints"),
        ("QGC plans", ".plan"),
        ("schedules", ".schedule.json"),
        ("params", ".parm"),
    ):
        names = sorted(m.name for m in missions if m.name.endswith(suffix))
        if names:
            click.echo(f"  {label + ':':<11}{', '.join(names)}   (in {out})")
    flown = [Path(w) for w in report.written]
    click.echo(
        f"  flight:    {out / 'flight.json'}; "
        + ", ".join(sorted(str(f.relative_to(out)) for f in flown if f.suffix in (".csv", ".tlog", ".parquet", ".png")))
    )
    click.echo(f"  replay:    {rrd}   (open with: rerun {rrd})")
    click.echo(f"  figures:   {', '.join(str(f) for f in figures)}")
    click.echo(f"  maps:      {', '.join(str(f) for f in maps)}   (GeoJSON for QGIS, KML for Google Earth)")
    if not report.passed:
        sys.exit(EXIT_FLIGHT_FAILED)


@cli.command(context_settings={"ignore_unknown_options": True})  # a negative LON is not an option
@click.argument("lat_deg", type=click.FloatRange(-90.0, 90.0), metavar="LAT")
@click.argument("lon_deg", type=click.FloatRange(-180.0, 180.0), metavar="LON")
@click.option(
    "--grid",
    type=click.Path(path_type=Path),
    default=None,
    help="Geoid grid file (egm96_15.gtx, us_nga_egm96_15.tif, egm08_25.gtx, ...); default: $CMPIO_GEOID_GRID, "
    "then PROJ's data folders.",
)
def geoid(lat_deg, lon_deg, grid) -> None:
    """Print the geoid undulation N at LAT LON (degrees), for a scenario's origin.geoid_undulation_m."""
    from planner.geoid import GeoidError, find_grid, undulation_m

    try:
        path = find_grid(grid)
        n = undulation_m(lat_deg, lon_deg, path)
    except GeoidError as err:
        raise CliError(str(err)) from None
    click.echo(f"N = {n:.2f} m at ({lat_deg:g}, {lon_deg:g}) from {path} (bilinear)")
    click.echo(f"  scenario: [origin] geoid_undulation_m = {n:.1f}")


def _summary(plan: dict, report) -> str:
    """The closing table of `cmpio run`, from the plan and the flight just flown (the report that
    flight.json was written from: not read back)."""
    res = report.result
    by_name = {u.name: u for u in res.uavs}
    min_sep: dict[str, float] = {}
    for pair in res.pairs:
        vals = [v for v in (pair.min_early_m, pair.min_late_m) if v is not None]
        if not vals:
            continue  # the pair never flew at the same time
        m = min(vals)
        for n in (pair.a, pair.b):
            min_sep[n] = min(min_sep.get(n, float("inf")), m)
    lines = [f"{'UAV':<8} {'length km':>9} {'L/T m/s':>9} {'arrival s':>9} {'min sep m':>9} {'clearance m':>11}"]
    for u in plan["uavs"]:
        f = by_name.get(u["name"])
        arr = None if f is None else f.arrival_time_s
        clearance = float("nan") if f is None or f.min_clearance_m is None else f.min_clearance_m
        lines.append(
            f"{u['name']:<8} {u['length_m'] / 1000:>9.3f} {u['speed_mps']:>9.2f} "
            f"{(f'{arr:.1f}' if arr is not None else '-'):>9} "
            f"{min_sep.get(u['name'], float('nan')):>9.0f} {clearance:>11.0f}"
        )
    lines.append(
        "L/T: the plan's mean ground speed; the missions command each leg's airspeed (EAS, in <UAV>.schedule.json)"
    )
    spread = res.arrival_spread_s
    lines.append(
        f"arrival spread {'-' if spread is None else f'{spread:.2f}'} s; flight checks "
        f"{'PASSED' if report.passed else 'FAILED'}"
    )
    lines.extend(f"  failure: {s}" for s in res.failures)
    return "\n".join(lines)


def main() -> None:
    try:
        cli.main(standalone_mode=False)
    except click.exceptions.Exit as err:
        sys.exit(err.exit_code)
    except click.exceptions.Abort:
        _fail("aborted", 130)
    except click.ClickException as err:
        _fail(err.format_message())
    except (ScenarioError, MissionError, FlightError, CliError) as err:
        _fail(str(err))
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    except OSError as err:
        name = getattr(err, "filename", "") or ""
        _fail(f"{name}: {err.strerror or err}" if name else f"{err.strerror or err} (no file named by the system)")
    except MemoryError:
        _fail(
            "out of memory: the scenario or the run asks for more than this machine has (a smaller "
            "population, space or number of runs)",
            EXIT_INTERNAL,
        )
    except Exception as err:  # a bug or a case no check caught: one line, the trace only on request
        if "--debug" in sys.argv[1:]:
            raise
        text = " ".join(str(err).split())[:200]
        _fail(
            f"unexpected {type(err).__name__}: {text} (please report it with the command; --debug shows the traceback)",
            EXIT_INTERNAL,
        )


if __name__ == "__main__":
    main()
