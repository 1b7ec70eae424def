"""The `cmpio` command line: thin commands over the library functions.

Exit statuses: 0 success; 1 an unexpected error (one line; `cmpio --debug ...` shows the traceback);
2 bad input (scenario, mission file, option, folder); 3 no feasible plan; 4 a flight check failed
(or an execution aborted); 5 `cmpio execute`'s pre-flight said no-go (nothing was armed).
Domain errors print one line `cmpio: error: ...`, never a traceback.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import click

from flightsim.errors import FlightError
from mission.items import MissionError
from planner.files.atomic import json_bytes
from planner.files.folder import LOCKED, PlanFolder
from planner.optimizer import DEFAULT_PLANNER, PLANNERS
from planner.world.scenario import ScenarioError, load_scenario

EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3
EXIT_FLIGHT_FAILED = 4
EXIT_NO_GO = 5
EXIT_INTERNAL = 1


class CliError(Exception):
    """A problem with the command's input, reported as one line with exit status 2."""


class _NamesItsRange:
    """A click number range whose answer to what is not a number gives the allowed range too (click's
    own says only "'x' is not a valid integer range"); the range is written from its public bounds."""

    kind, number = "a number", float

    def convert(self, value, param, ctx):
        try:
            self.number(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not {self.kind}; allowed {self.allowed()}.", param, ctx)
        return super().convert(value, param, ctx)

    def allowed(self) -> str:
        lo = "" if self.min is None else f"{self.min}{'<' if self.min_open else '<='}"
        hi = "" if self.max is None else f"{'<' if self.max_open else '<='}{self.max}"
        return f"{lo}x{hi}"


class IntIn(_NamesItsRange, click.IntRange):
    kind, number = "an integer", int


class FloatIn(_NamesItsRange, click.FloatRange):
    pass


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


# folder -> its lock's descriptor (planner/files/folder.py holds them; tests/cli/in_process.py lets them go)
_LOCKED = LOCKED


def _lock(folder: Path) -> None:
    """One cmpio command per folder at a time (planner/files/folder.py `PlanFolder.lock`)."""
    PlanFolder(folder, CliError).lock()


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


def _say(text: str) -> None:
    """A step's start or end line: on stdout with the plan's own lines (stderr holds only the live bar,
    warnings and the one-line error), so a log or a pipe sees each long step begin and end."""
    click.echo(f"  {text}")


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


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
    that no longer belong were removed (planner/files/run_manifest.py)."""
    warn = lambda text: click.echo(f"  warning: {text}", err=True)  # noqa: E731
    removed = PlanFolder(out).record(step, outputs, inputs, warn=warn)
    if removed:
        shown = ", ".join(removed[:6]) + (f" and {len(removed) - 6} more" if len(removed) > 6 else "")
        click.echo(f"  removed {len(removed)} outputs of an older run that no longer belong here: {shown}")


def _mission_inputs(out: Path) -> list[str]:
    """What a flight is made from: the plan and the missions of its UAVs."""
    from flightsim.plan_inputs import INPUT_SUFFIXES

    folder = PlanFolder(out, FlightError)
    missions = folder.step_outputs("mission")
    if not missions:  # a folder from before manifests: the mission files of the plan's UAVs
        names = [u["name"] for u in folder.plan()["uavs"]]
        missions = [f"{n}{s}" for n in names for s in INPUT_SUFFIXES]
    return [*PLAN_FILES, *missions]


def record_flight(out: Path, written, step: str = "flight") -> None:
    _record(out, step, written, _mission_inputs(out))


def record_replay(out: Path, written) -> None:
    _record(out, "replay", written, [*PLAN_FILES, "flight.json", "convergence.json", "monte_carlo_tracks.parquet"])


# Mission files the planning stage built for a folder (`do_plan`), written by `do_missions` in the same process
# when asked for with the same options: {out: ((alt_frame, firmware, start_time), files)}.
_STAGED: dict[Path, tuple[tuple, list]] = {}


def _process_age_s() -> float | None:
    """Seconds since this process started (Linux: its start time in /proc against the boot clock)."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        ticks = os.sysconf("SC_CLK_TCK")
        return max(0.0, time.clock_gettime(time.CLOCK_BOOTTIME) - int(fields[19]) / ticks)
    except (OSError, ValueError, IndexError, AttributeError):
        return None


def do_plan(
    scenario_path: Path,
    out: Path,
    seed: int,
    algorithm: str,
    independent: bool,
    force: bool = False,
    alt_frame: str = "relative",
    firmware: str = "ardupilot",
    start_time: str | None = None,
) -> dict:
    """Plan and write scenario.toml, plan.json and timing.json into out. Returns plan.json's content.
    Its last stage builds every mission file (with alt_frame, firmware, start_time) as `cmpio mission`
    would: a plan whose missions cannot be written is infeasible, with the reason.

    timing.json keeps apart the process's start-up (interpreter and imports, up to this call), the
    one-off work (reading the scenario, the terrain envelope, the planner's modules, the compiled
    kernels where they are used), the planning itself and the phase stage."""
    from planner.plan import plan_scenario, prepare
    from planner.resources import WARN_PLAN_S, check_plan_resources
    from planner.world.dem import scenario_folder_files

    startup = _process_age_s()
    t_one = time.perf_counter()
    scenario = load_scenario(scenario_path)
    est = check_plan_resources(scenario, str(scenario_path), force, algorithm=algorithm)  # before the folder is touched
    out = _out_dir(out)
    kernels = prepare(scenario, algorithm, cooperative=not independent)
    one_off = time.perf_counter() - t_one
    alg = scenario.algorithm
    _say(
        f"planning {scenario.name} ({algorithm}): {len(scenario.uavs)} UAVs x population {alg.population} x "
        f"{alg.waypoints} waypoints, estimated at most {_duration(est.seconds)}"
    )
    if est.seconds > WARN_PLAN_S:
        _say(
            f"note: about {_duration(est.seconds)} (planner/resources.py's estimate); fewer algorithm.waypoints, "
            "algorithm.population or iterations shorten it"
        )
    bar, callback = _progress(f"planning {scenario.name} ({algorithm})")
    t0 = time.perf_counter()
    try:
        result = plan_scenario(scenario, algorithm=algorithm, seed=seed, cooperative=not independent, callback=callback)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    _say(f"planned in {wall:.1f} s ({result.evaluations} path evaluations)")
    plan = result.to_dict()
    inputs = scenario_folder_files(scenario_path, scenario.terrain.dem)  # scenario.toml (+ its raster)
    scenario_bytes = dict(inputs)["scenario.toml"]
    plan["scenario_file"] = scenario_path.name
    plan["scenario_sha256"] = hashlib.sha256(scenario_bytes).hexdigest()  # the scenario.toml beside it
    # The last stage of planning: the start and end phases (holds, run-ins, end loiters) and every mission
    # file are built as `cmpio mission` builds them; a plan whose missions cannot be written is infeasible.
    t1 = time.perf_counter()
    _STAGED.pop(out.resolve(), None)
    if plan["feasible"]:
        import gc

        from mission.export import mission_problem

        # the plan as `cmpio mission` reads plan.json back (compact: the same values, C-encoded, 4x faster)
        as_read = json.loads(json.dumps(plan, allow_nan=False))
        # The planner's objects (and numba's) stay to the end: the stage's collections skip them. No
        # gc.collect() first: after a plan it found nothing to free (24 and 96 UAVs) and took 56-75 ms.
        gc.freeze()
        problem, files = mission_problem(as_read, out / "plan.json", scenario, out / "scenario.toml", alt_frame,
                                         firmware, start_time)  # fmt: skip
        if problem:
            plan["feasible"] = False
            plan["reasons"] = [*plan["reasons"], f"missions: {problem}"]
        else:
            _STAGED[out.resolve()] = ((alt_frame, firmware, start_time), files)
        _say(f"phase stage (holds, run-ins, end loiters, mission files) in {time.perf_counter() - t1:.1f} s")
    timing = {
        "startup_s": None if startup is None else round(startup, 3),
        "one_off_s": round(one_off, 3),
        "planning_wall_s": round(wall, 3),
        "evaluations_per_s": round(result.evaluations / wall, 1),
        "phases_wall_s": round(time.perf_counter() - t1, 3),
        "compiled_kernels": kernels,
    }
    # One batch: all three staged before any is renamed (a full disk leaves the old ones), plan.json last.
    PlanFolder(out).write(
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
    staged = _STAGED.pop(Path(plan_dir).resolve(), None)
    if staged is not None and staged[0] == (alt_frame, firmware, start_time):  # built by this run's planning
        try:
            files = PlanFolder(plan_dir).write(staged[1])
        except OSError as err:
            raise MissionError(
                f"{err.filename or plan_dir}: cannot write ({err.strerror}); no mission file was written"
            ) from None
    else:  # built here: announced once the inputs are checked (the phases can take a while)
        t0 = time.perf_counter()
        files = export_missions(
            plan_dir,
            alt_frame=alt_frame,
            firmware=firmware,
            allow_infeasible=allow_infeasible,
            start_time_utc=start_time,
            say=_say,
        )
        _say(f"missions: {len(files)} files written in {time.perf_counter() - t0:.1f} s")
    if onboard:
        # The script is made from the files just written (mission items, schedules, .parm); its own
        # files go in a second all-or-nothing write (mission.export writes its batch itself).
        from flightsim.groundstation.onboard import onboard_files

        try:
            extra = onboard_files(plan_dir)
            written = PlanFolder(plan_dir).write(extra)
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
    type=IntIn(0, 2**32 - 1),
    help="Seed of the planner's random generator: the same seed gives the same plan, byte for byte.",
)
ALGORITHM_OPT = click.option(
    "--algorithm",
    default=DEFAULT_PLANNER,
    show_default=True,
    type=ALGORITHMS,
    help="Planner. route+cma (default): a grid route per UAV refined by CMA-ES, the shortest feasible sets "
    "in docs/validation.md; cm-pio: the paper's Cauchy mutant PIO; pio: plain PIO; route+cm-pio, "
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
    type=IntIn(1, 1000),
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
WORKERS_OPT = click.option(
    "--workers",
    default=None,
    type=IntIn(1, 256),
    help="Processes of the local pool that fly the --runs (default: one per core this process may use); "
    "every count gives the same bytes.",
)
FLIGHT_DRAWS = "Seed of the flights' draws (turbulence, hold phases, Monte Carlo forecast errors)"


def flight_options(seed_flag: str, seed_note: str):
    """The flight step's options that `fly` and `run` share, as one block in this order: --runs, the
    flights' seed (`fly --seed`, `run --flight-seed`: there --seed is the planner's), --keep-schedule,
    --scheduler, --workers. The seed reaches the command as `flight_seed`."""
    seed = click.option(
        seed_flag,
        "flight_seed",
        default=0,
        show_default=True,
        type=IntIn(0, 2**32 - 1),
        help=FLIGHT_DRAWS + seed_note,
    )
    block = (RUNS_OPT, seed, KEEP_SCHEDULE_OPT, SCHEDULER_OPT, WORKERS_OPT)

    def apply(command):
        for option in reversed(block):  # as if stacked in the block's order
            command = option(command)
        return command

    return apply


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
    "memory or more than 2 hours (what no plan can fly, such as more waypoints than the legs allow, is "
    "refused anyway).",
)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cmpio")
@click.option("--debug", is_flag=True, help="Show the Python traceback of an unexpected error.")
def cli(debug: bool) -> None:
    """Plan cooperative multi-UAV missions (the route stage with CMA-ES by default, the paper's CM-PIO
    and PIO on request), export them as MAVLink missions, prove them in JSBSim or ArduPlane SITL flight,
    and fly them on real vehicles (`cmpio execute`)."""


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
    p = do_plan(scenario, out, seed, algorithm, independent, force, alt_frame, firmware, start_time)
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
    type=FloatIn(0.0, 5.0),
    help="Scale of the wind zones' winds in the nominal flight (the forecast wind is flown as it is).",
)
@flight_options("--seed", "; not the planner's seed.")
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
    type=IntIn(1, 200),
    help="SITL simulation speed-up over the wall clock (default: 60 / number of UAVs, 5-20).",
)
@click.option(
    "--sitl-terrain",
    is_flag=True,
    hidden=True,
    help="Deprecated: the scenario's terrain is SITL's ground by default now (see --sitl-flat-ground).",
)
@click.option(
    "--sitl-flat-ground",
    is_flag=True,
    help="--engine ardupilot: serve no terrain, SITL's ground is flat at each home's altitude (default: "
    "the scenario's terrain, served as TERRAIN_DATA, is SITL's ground). See docs/howto/sitl.md.",
)
@click.option(
    "--sitl-wind",
    "sitl_wind",
    default=None,
    metavar="SPEED_MPS@FROM_DEG",
    help="--engine ardupilot: SITL's background wind (the truth) at the routes' mean altitude instead of "
    "the scenario's forecast there, e.g. 5@110 for 5 m/s from 110 deg (a layered forecast is shifted by "
    "the difference; the wind zones are still served): a flight that tests a forecast error (use with "
    "--keep-schedule).",
)
@click.option("--force", is_flag=True, help="Fly a Monte Carlo even where its estimate is over 6 hours.")
def fly(
    plan_dir,
    aircraft,
    wind_scale,
    runs,
    flight_seed,
    engine,
    ardupilot,
    speedup,
    sitl_terrain,
    sitl_flat_ground,
    sitl_wind,
    keep_schedule,
    force,
    workers,
    scheduler,
) -> None:
    """Fly every mission of PLAN_DIR and check separation, arrival, spread, clearance and wind zones."""
    for flag, given in (("--sitl-terrain", sitl_terrain), ("--sitl-flat-ground", sitl_flat_ground)):
        if given and engine != "ardupilot":
            raise CliError(f"{flag} is for --engine ardupilot (JSBSim flies over the scenario's terrain)")
    if sitl_terrain and sitl_flat_ground:
        raise CliError("--sitl-terrain and --sitl-flat-ground contradict each other; give --sitl-flat-ground alone")
    if sitl_terrain:
        click.echo("note: --sitl-terrain is the default now and will be removed; leave it out", err=True)
    if sitl_wind is not None and engine != "ardupilot":
        raise CliError("--sitl-wind is for --engine ardupilot (a JSBSim Monte Carlo draws forecast errors itself)")
    wind_truth = _wind_option(sitl_wind) if sitl_wind is not None else None
    d = _plan_dir(plan_dir)
    from flightsim.fly import fly_plan_dir

    if engine == "ardupilot":
        from flightsim.engine import engine_named

        if wind_scale != 1.0 or aircraft is not None or scheduler is not None or workers is not None:
            raise CliError(
                "--engine ardupilot flies the nominal case once with ArduPlane's own airframe; "
                "--runs, --wind-scale, --aircraft, --workers and --scheduler are for the JSBSim engine"
            )
        sitl = engine_named(
            "ardupilot", binary=ardupilot, speedup=speedup, serve_terrain=not sitl_flat_ground, wind_truth=wind_truth
        )
        # the engine flies, flightsim/fly.py checks and writes DIR/ardupilot/ (a Monte Carlo: the engine says why not)
        report = fly_plan_dir(d, runs=runs, seed=flight_seed, progress=True, keep_schedule=keep_schedule, engine=sitl)
        record_flight(d, report.written, "sitl")
    else:
        report = fly_plan_dir(
            d,
            aircraft=aircraft,
            wind_scale=wind_scale,
            runs=runs,
            seed=flight_seed,
            progress=True,
            keep_schedule=keep_schedule,
            force=force,
            workers=workers,
            scheduler=scheduler,
            warn=_warn,
        )
        record_flight(d, report.written)
    click.echo(report.table())
    if not report.passed:
        sys.exit(EXIT_FLIGHT_FAILED)


@cli.command()
@PLAN_DIR_ARG
@click.option(
    "--link",
    "link_pairs",
    multiple=True,
    metavar="UAV=CONNECTION",
    help="A UAV's MAVLink connection (pymavlink form): udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT, "
    "/dev/ttyUSB0,57600. Repeat for every UAV; UAVs behind one router may share one connection "
    "(told apart by sysid = SYSID_THISMAV of their .parm).",
)
@click.option(
    "--links",
    "links_file",
    default=None,
    type=click.Path(path_type=Path, dir_okay=False),
    help='A TOML file naming each UAV\'s connection: [links] UAV1 = "udpin:0.0.0.0:14551" (--link adds to it).',
)
@click.option(
    "--check-params",
    is_flag=True,
    help="Only read the .parm's parameters from each vehicle and compare them; never set them "
    "(default: set each one and read it back).",
)
@click.option(
    "--no-keep-schedule",
    "no_keep",
    is_flag=True,
    help="Do not trim the airspeed to the schedule after the release (default: keep the schedule).",
)
@click.option(
    "--max-clock-skew",
    default=1.0,
    show_default=True,
    type=FloatIn(0.01, 3600.0),
    help="Pre-flight: the largest difference, in s, between a vehicle's GPS UTC and the fleet's. "
    "SITL vehicles at a speed-up run their own simulated clocks: give it room (e.g. 120).",
)
@click.option(
    "--hold-laps",
    default=6.0,
    show_default=True,
    type=FloatIn(3.0, 50.0),
    help="Laps of the holds between the last hold capture and the earliest gate (the common route start "
    "less the longest run-in), when the missions "
    "were written without --start-time: the phase lock's room (with fewer than 3 the last vehicle to "
    "capture cannot always shift its phase in time, and is then held, not released late).",
)
@click.option(
    "--link-lost",
    "link_lost_s",
    default=20.0,
    show_default=True,
    type=FloatIn(1.0, 600.0),
    help="Seconds of silence after which a vehicle's link is reported lost (its own failsafe decides then).",
)
@click.option(
    "--on-breach",
    default="warn",
    show_default=True,
    type=click.Choice(["warn", "loiter"]),
    help="A predicted separation breach: report it (warn), or also put the later-scheduled vehicle "
    "of the pair in LOITER where it is.",
)
@click.option(
    "--predict",
    "predict_s",
    default=60.0,
    show_default=True,
    type=FloatIn(5.0, 600.0),
    help="The separation monitor's prediction horizon in s (straight-line closest approach).",
)
@click.option(
    "--out",
    "out",
    default=None,
    type=click.Path(path_type=Path, file_okay=False),
    help="Folder for execution.json, the tlogs and trajectories (default: a new PLAN_DIR/executions/<UTC time>/).",
)
@click.option(
    "--onboard",
    is_flag=True,
    help="The vehicles run cmpio's on-board timing script (cmpio mission --onboard): pre-flight also "
    "checks the script runs, the common start is set as each vehicle's CMT_WEEK/CMT_TOW before the first "
    "launch, and the ground station only watches (no release, no speed command from the ground).",
)
@click.option(
    "--start-in",
    "start_in_s",
    default=None,
    type=FloatIn(60.0, 86400.0),
    help="--onboard: the route start this many seconds after the go (default: the schedules' "
    "--start-time, else 240 s per UAV for the launches plus the holds' laps).",
)
@click.option(
    "--quiet-after-launch",
    is_flag=True,
    help="--onboard: after the last vehicle is armed send nothing more, not even heartbeats (the "
    "timing is on board; this is how a link cut is tested). Ctrl-C still commands the abort.",
)
@click.option("--yes", is_flag=True, help="Launch without asking once every vehicle is go (for scripts).")
def execute(
    plan_dir,
    link_pairs,
    links_file,
    check_params,
    no_keep,
    max_clock_skew,
    hold_laps,
    link_lost_s,
    on_breach,
    predict_s,
    out,
    onboard,
    start_in_s,
    quiet_after_launch,
    yes,
) -> None:
    """Fly PLAN_DIR's missions on real (or SITL) vehicles over MAVLink links: pre-flight every vehicle,
    then launch, hold, release each at its gate, keep the schedule and watch the separation.

    \b
    1. Pre-flight, per vehicle: heartbeat (fixed-wing ArduPilot, sysid of its .parm), the .parm's
       parameters set and read back, the mission uploaded and read back, home, EKF origin, 3D GPS fix,
       GPS UTC; then a go/no-go table. Nothing is armed unless every vehicle is go and you confirm.
    2. The operation, on the vehicles' GPS clock: vehicles armed in AUTO one after the other (each when
       the previous one circles its hold), the common route start fixed when all hold, each released
       at its gate, its airspeed trimmed to the schedule, one live line per UAV.
    3. Ctrl-C aborts: vehicles on the ground stay there, holding ones keep holding, released ones are
       put in LOITER where they are. Ctrl-C twice quits at once.
    4. execution.json (the flight checks from the telemetry), one .tlog and trajectory per UAV.

    Exit status 0 passed, 4 a check failed or aborted, 5 pre-flight no-go (nothing armed).
    """
    from flightsim.groundstation.execute import ExecuteOptions, execution_folder, parse_links
    from flightsim.groundstation.execute import execute as run_execute
    from flightsim.groundstation.fleet import FleetOptions
    from flightsim.groundstation.fleet_plan import load_fleet_plan

    d = _plan_dir(plan_dir)
    fleet = load_fleet_plan(d)
    conns = parse_links(link_pairs, links_file, [u.name for u in fleet.uavs])
    if (start_in_s is not None or quiet_after_launch) and not onboard:
        raise CliError("--start-in and --quiet-after-launch are for --onboard (the vehicles time themselves)")
    if not yes and not sys.stdin.isatty():
        raise CliError("execute: no terminal to confirm the launch on; pass --yes to launch when every vehicle is go")
    folder = execution_folder(d, out)
    opts = ExecuteOptions(
        fleet=FleetOptions(
            keep_schedule=not no_keep,
            hold_laps=hold_laps,
            link_lost_s=link_lost_s,
            on_breach=on_breach,
            predict_s=predict_s,
            onboard=onboard,
            quiet_after_launch=quiet_after_launch,
        ),
        check_params=check_params,
        max_clock_skew_s=max_clock_skew,
        start_in_s=start_in_s,
    )
    confirm = None if yes else (lambda table: click.confirm(f"Launch {len(fleet.uavs)} vehicles?", default=False))
    report = run_execute(
        fleet,
        conns,
        opts,
        folder,
        confirm=confirm,
        display=_live_display(),
        say=lambda s: click.echo(s, err=True),
        on_fleet=_abort_on_ctrl_c,
    )
    click.echo(report.table())
    if not report.go:
        sys.exit(EXIT_NO_GO)
    if not report.passed:
        sys.exit(EXIT_FLIGHT_FAILED)


def _abort_on_ctrl_c(fleet) -> None:
    """The first Ctrl-C aborts the operation (safe modes, then the report); the second quits at once."""
    import signal

    def handler(signum, frame):
        signal.signal(signal.SIGINT, signal.default_int_handler)
        click.echo("\ncmpio: aborting (Ctrl-C again quits without commanding the vehicles)", err=True)
        fleet.abort()

    signal.signal(signal.SIGINT, handler)


def _live_display():
    """Live lines on a terminal (redrawn in place), else the lines every 10 s."""
    state = {"n": 0, "last": -math.inf}
    tty = sys.stderr.isatty()

    def show(lines: list[str]) -> None:
        if tty:
            if state["n"]:
                sys.stderr.write(f"\x1b[{state['n']}F")
            sys.stderr.write("".join(f"\x1b[2K{ln}\n" for ln in lines))
            sys.stderr.flush()
            state["n"] = len(lines)
        elif time.monotonic() - state["last"] >= 10.0:
            state["last"] = time.monotonic()
            click.echo("\n".join(lines), err=True)

    return show


def _warn(text: str) -> None:
    click.echo(f"  warning: {text}", err=True)


def _wind_option(text: str) -> tuple[float, float]:
    speed, sep, frm = text.partition("@")
    try:
        s, f = float(speed), float(frm)
    except ValueError:
        s = f = math.nan
    if not sep or not (0.0 <= s <= 40.0) or not (0.0 <= f <= 360.0):
        raise CliError(
            f"--sitl-wind {text}: expected SPEED_MPS@FROM_DEG, speed 0-40 m/s, direction 0-360 deg (e.g. 5@110)"
        )
    return s, f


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
@click.option(
    "--flight",
    "flight",
    default=None,
    metavar="SUBFOLDER",
    help="Replay another flight of this plan than the JSBSim one: `ardupilot` (cmpio fly --engine "
    "ardupilot) or `executions/<time>` (cmpio execute); its replay and figures go into that folder.",
)
def replay(plan_dir, monte_carlo, flight) -> None:
    """Write PLAN_DIR/replay.rrd (open it with `rerun PLAN_DIR/replay.rrd`), the figures (figures/*.png)
    and the maps (map.geojson for QGIS, map.kml for Google Earth). With --flight, of that flight,
    into its own folder."""
    from flightsim.plan_folder import read_plan_folder

    d = _plan_dir(plan_dir)
    flight_dir = None
    if flight is not None:
        flight_dir = (d / flight).resolve()
        if d.resolve() not in flight_dir.parents:
            raise CliError(f"--flight {flight}: must be a folder inside {d} (ardupilot, executions/<time>)")
    folder = read_plan_folder(d, flight_dir)  # read once for the replay and the figures
    if folder.stale_flight is not None:
        click.echo(f"  warning: {folder.stale_flight}", err=True)
    rrd, figures, maps = _write_reports(folder, monte_carlo)
    if flight_dir is None:  # a sub-flight's replay lives and goes with its flight's folder
        record_replay(d, [rrd, *figures, *maps])
    for f in [rrd, *figures, *maps]:
        click.echo(str(f))
    if folder.convergence is None:
        click.echo(
            "  (no convergence.png: it needs DIR/convergence.json, which `cmpio run` and "
            "`cmpio plan --convergence` write)"
        )


def _write_reports(folder, monte_carlo: str | int = "all") -> tuple[Path, list[Path], list[Path]]:
    """The replay, the figures and the maps of a plan folder already read, each step announced (the replay of
    a 1000-run Monte Carlo takes a while)."""
    from flightsim.figures import write_figures
    from flightsim.map_export import write_map_exports
    from flightsim.replay import write_replay

    t0 = time.perf_counter()
    _say(f"replay: writing {folder.out_dir / 'replay.rrd'} ...")
    rrd = write_replay(folder, monte_carlo, warn=lambda text: click.echo(f"  warning: {text}", err=True))
    _say(f"replay: figures ({time.perf_counter() - t0:.1f} s so far) ...")
    figures = write_figures(folder)
    _say(f"replay: maps ({time.perf_counter() - t0:.1f} s so far) ...")
    maps = write_map_exports(folder)
    _say(f"replay: done in {time.perf_counter() - t0:.1f} s")
    return rrd, figures, maps


def write_convergence(scenario_path: Path, out: Path, seed: int) -> Path:
    """PIO and CM-PIO best fitness per iteration, each UAV planned on its own (Figure 6)."""
    from planner.convergence import convergence_curves

    scenario = load_scenario(scenario_path)
    bars = []

    def on_run(alg: str):
        for b in bars:
            b.close()
        _say(f"convergence: planning every UAV alone with {alg} ({len(scenario.uavs)} runs of one flock each)")
        bar, callback = _progress(f"convergence {alg}")
        bars.append(bar)
        return callback

    t0 = time.perf_counter()
    try:
        curves = convergence_curves(scenario, seed, on_run)
    finally:
        for b in bars:
            b.close()
    _say(f"convergence: done in {time.perf_counter() - t0:.1f} s")
    path = PlanFolder(out).write_one("convergence.json", json_bytes(curves))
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
@flight_options("--flight-seed", ", as `cmpio fly --seed`; --seed is the planner's.")
@click.option(
    "--no-convergence",
    is_flag=True,
    help="Skip step 4, the independent PIO and CM-PIO runs that only draw the convergence figure.",
)
@click.option(
    "--force",
    is_flag=True,
    help="Plan even where the resource estimate says it needs more than half of this machine's memory or "
    "more than 2 hours, and fly a Monte Carlo even where its estimate is over 6 hours.",
)
def run(
    scenario,
    out,
    seed,
    algorithm,
    independent,
    aircraft,
    alt_frame,
    firmware,
    runs,
    flight_seed,
    keep_schedule,
    scheduler,
    workers,
    no_convergence,
    force,
) -> None:
    """Plan, write missions, fly them, and write the replay and figures, in one go."""
    from flightsim.fly import fly_plan_dir
    from flightsim.plan_folder import read_plan_folder
    from planner.resources import check_flyable

    # a bad scenario, or one no plan can fly, is its one-line error before the first step is announced
    check_flyable(load_scenario(scenario), str(scenario))
    click.echo(f"[1/5] planning {scenario} ...")
    p = do_plan(scenario, out, seed, algorithm, independent=independent, force=force, alt_frame=alt_frame,
                firmware=firmware)  # fmt: skip
    _print_plan(p, out)
    if not p["feasible"]:
        click.echo("stopping: the plan is infeasible (see the reasons above); no missions written")
        sys.exit(EXIT_INFEASIBLE)
    click.echo("[2/5] writing missions ...")
    missions = do_missions(out, alt_frame, firmware, allow_infeasible=False)
    click.echo("[3/5] flying the missions in JSBSim ...")
    report = fly_plan_dir(
        out,
        aircraft=aircraft,
        progress=True,
        runs=runs,
        seed=flight_seed,
        keep_schedule=keep_schedule,
        scheduler=scheduler,
        workers=workers,
        warn=_warn,
        force=force,
    )
    record_flight(out, report.written)
    if no_convergence:
        click.echo("[4/5] convergence of PIO and CM-PIO: skipped (--no-convergence)")
    else:
        click.echo("[4/5] convergence of PIO and CM-PIO (independent, for the figures) ...")
        write_convergence(scenario, out, seed)
    click.echo("[5/5] replay and figures ...")
    folder = read_plan_folder(out)
    rrd, figures, maps = _write_reports(folder)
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
@click.argument("lat_deg", type=FloatIn(-90.0, 90.0), metavar="LAT")
@click.argument("lon_deg", type=FloatIn(-180.0, 180.0), metavar="LON")
@click.option(
    "--grid",
    type=click.Path(path_type=Path),
    default=None,
    help="Geoid grid file (egm96_15.gtx, us_nga_egm96_15.tif, egm08_25.gtx, ...); default: $CMPIO_GEOID_GRID, "
    "then PROJ's data folders.",
)
def geoid(lat_deg, lon_deg, grid) -> None:
    """Print the geoid undulation N at LAT LON (degrees), for a scenario's origin.geoid_undulation_m."""
    from planner.world.geoid import GeoidError, find_grid, undulation_m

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
