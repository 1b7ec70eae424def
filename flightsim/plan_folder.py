"""A plan folder as the replay and the figures read it (`FlownFolder`): scenario, plan, schedules,
trajectories and flight report, with the pairwise separations and the flight events derived from them.
Its files are read through the folder's one reader (planner/files/folder.py `PlanFolder`); this module owns
the formats of the flight's outputs as a reader sees them (trajectory CSV, flight.json, convergence.json).

No Rerun and no matplotlib here, so that the figures do not load the viewer's SDK and the replay does
not load matplotlib.
"""

from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flightsim.errors import FlightError
from flightsim.outputs import TRAJECTORY_COLUMNS
from mission.items import MissionError
from mission.reader import plan_digest
from planner.files.folder import PlanFolder
from planner.files.safe_read import is_finite_number
from planner.world.scenario import Scenario

UAV_COLORS = (
    (230, 75, 60),
    (40, 120, 230),
    (250, 190, 30),
    (150, 80, 200),
    (30, 170, 110),
    (240, 120, 200),
    (120, 80, 40),
    (20, 190, 210),
    (140, 140, 140),
    (170, 200, 40),
    (255, 140, 30),
    (30, 40, 140),
)


def uav_color(index: int) -> tuple[int, int, int]:
    """The UAV's colour in every figure and the replay: twelve distinct ones, then hues a golden angle
    apart (no two UAVs of a 24-UAV plan share a colour; with six colours F1 and F7 were both red)."""
    if index < len(UAV_COLORS):
        return UAV_COLORS[index]
    import colorsys

    h = (index * 0.618033988749895) % 1.0
    lightness = 0.45 if (index // len(UAV_COLORS)) % 2 else 0.6
    r, g, b = colorsys.hls_to_rgb(h, lightness, 0.75)
    return round(255 * r), round(255 * g), round(255 * b)


# ---------------------------------------------------------------- reading a plan folder


@dataclass(frozen=True)
class Trajectory:
    """One flown trajectory as written by the flight step. `cols[name]` has shape (n,) for every
    name in TRAJECTORY_COLUMNS; `xyz_m` is (n, 3) in the local frame."""

    name: str
    path: Path
    cols: dict[str, np.ndarray]

    @property
    def t_s(self) -> np.ndarray:
        return self.cols["t_s"]

    @property
    def xyz_m(self) -> np.ndarray:
        return np.column_stack([self.cols["x_m"], self.cols["y_m"], self.cols["z_m"]])


@dataclass(frozen=True)
class FlownFolder:
    """Everything in a plan folder, read and checked. Optional files are None or absent from the dicts."""

    path: Path
    scenario: Scenario
    plan: dict[str, Any]
    waypoints_m: dict[str, np.ndarray]  # planned path per UAV, (n_wp, 3)
    trajectories: dict[str, Trajectory]  # flown paths, only the UAVs that have a trajectory file
    flight: dict[str, Any] | None
    convergence: dict[str, Any] | None
    # Why flight.json and the trajectories were left out (they were flown from another plan.json), or None.
    stale_flight: str | None = None
    # Where the flight was read from and its replay and figures go: the plan folder for the JSBSim
    # flight, DIR/ardupilot/ for a SITL flight, DIR/executions/<time>/ for a `cmpio execute` one.
    flight_dir: Path | None = None

    @property
    def out_dir(self) -> Path:
        return self.path if self.flight_dir is None else self.flight_dir

    @property
    def names(self) -> list[str]:
        return list(self.waypoints_m)

    def color(self, name: str) -> tuple[int, int, int]:
        return uav_color(self.names.index(name))

    @property
    def phase_switch_s(self) -> float:
        """Time at which the required separation drops from D to d: the flight report's
        `phase_switch_s` when there is one (so the replay agrees with the flight checks), otherwise
        `early_phase_fraction` of the planned arrival time (of the longest trajectory if none)."""
        switch = (self.flight or {}).get("phase_switch_s")
        if isinstance(switch, int | float) and np.isfinite(switch) and switch >= 0:
            return float(switch)
        arrival = self.plan.get("arrival_time_s")
        if not isinstance(arrival, int | float) or not np.isfinite(arrival) or arrival <= 0:
            ends = [float(tr.t_s[-1]) for tr in self.trajectories.values()]
            arrival = max(ends, default=0.0)
        return float(arrival) * self.scenario.cooperation.early_phase_fraction

    def required_separation_m(self, t_s: np.ndarray) -> np.ndarray:
        """D before the phase switch, d after it; shape of `t_s`."""
        c = self.scenario.cooperation
        return np.where(np.asarray(t_s) < self.phase_switch_s, c.early_separation_m, c.late_separation_m)


def _read_json(folder: PlanFolder, name: str, required: bool) -> dict[str, Any] | None:
    path = folder.file(name)
    if not required and not folder.present(name):
        return None
    if required and not path.exists():
        raise FlightError(f"{path}: no such file (is {path.parent} a plan folder?)")
    obj = folder.json(name, "JSON", FlightError)
    if not isinstance(obj, dict):
        raise FlightError(f"{path}: must hold a JSON object, got {type(obj).__name__}")
    return obj


def _stale(folder: PlanFolder, flight: dict[str, Any] | None) -> str | None:
    plan_dir = folder.path
    flown_from = None if flight is None else flight.get("plan_sha256")
    if flown_from is None:  # no flight, or one written before flights recorded their plan
        return None
    try:
        digest = plan_digest(folder)
    except MissionError as err:
        raise FlightError(str(err)) from None
    if flown_from == digest:
        return None
    return (
        f"{plan_dir / 'flight.json'} and the trajectories were flown from another plan.json than the one in "
        f"{plan_dir} (planned again since): left out; `cmpio mission` and `cmpio fly` replace them"
    )


def output_matches(plan_dir: Path | PlanFolder, flight: dict[str, Any], name: str, kind: str) -> bool:
    """Whether `name` in the folder is the file flight.json was written with (its `outputs` SHA-256);
    True for a flight.json written before flights listed their outputs."""
    outputs = flight.get("outputs")
    if not isinstance(outputs, dict):
        return True
    if name not in outputs:
        return False
    folder = plan_dir if isinstance(plan_dir, PlanFolder) else PlanFolder(plan_dir, FlightError)
    data = folder.read(name, name, kind, FlightError)
    return hashlib.sha256(data).hexdigest() == outputs[name]


def _mixed(folder: PlanFolder, flight: dict[str, Any], names: list[str]) -> str | None:
    """Why the flight outputs present do not belong to flight.json (a command killed among its renames,
    files copied in from another flight), or None."""
    plan_dir = folder.path
    odd = [n for n in names if (plan_dir / n).exists() and not output_matches(folder, flight, n, "trajectory")]
    if not odd:
        return None
    return (
        f"{plan_dir / odd[0]} is not the file {plan_dir / 'flight.json'} was written with (an interrupted write "
        f"or a file of another flight): the flight is left out; `cmpio fly` writes it again"
    )


def _flight_staleness(folder: PlanFolder, flight: dict[str, Any] | None, names: list[str]) -> str | None:
    """Why flight.json and the trajectories of the UAVs `names` do not belong to the folder's plan.json
    or to each other (FlownFolder.stale_flight), or None."""
    stale = _stale(folder, flight)
    if stale is None and flight is not None:
        stale = _mixed(folder, flight, [f"{n}.trajectory.csv" for n in names])
    return stale


def _read_waypoints(plan: dict[str, Any]) -> dict[str, np.ndarray]:
    """The planned paths of a plan.json read_plan_file has checked."""
    return {u["name"]: np.asarray(u["waypoints_m"], dtype=float) for u in plan["uavs"]}


def read_trajectory(path: Path, name: str, folder: PlanFolder | None = None) -> Trajectory:
    """Read `<name>.trajectory.csv` (through `folder`, the PlanFolder it is in, or its own folder's);
    raise FlightError naming the file on any problem."""
    path = Path(path)
    folder = folder if folder is not None and folder.path == path.parent else PlanFolder(path.parent, FlightError)
    text = folder.text(path.name, "trajectory", "trajectory", FlightError)
    header, _, body = text.partition("\n")
    if tuple(header.strip().split(",")) != TRAJECTORY_COLUMNS:
        raise FlightError(f"{path}: header must be exactly {','.join(TRAJECTORY_COLUMNS)}")
    try:
        table = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2)
    except ValueError as err:
        raise FlightError(f"{path}: not a numeric CSV table ({err})") from None
    if table.shape[0] < 2 or table.shape[1] != len(TRAJECTORY_COLUMNS):
        raise FlightError(f"{path}: needs at least 2 rows of {len(TRAJECTORY_COLUMNS)} columns")
    if not np.isfinite(table).all():
        raise FlightError(f"{path}: holds NaN or infinite values")
    if np.any(np.diff(table[:, 0]) <= 0):
        raise FlightError(f"{path}: t_s must increase strictly from row to row")
    return Trajectory(name=name, path=path, cols={c: table[:, k] for k, c in enumerate(TRAJECTORY_COLUMNS)})


def _check_flight(flight: dict[str, Any], path: Path) -> None:
    """The parts of flight.json the replay and the figures use have the types cmpio writes."""

    def bad(key: str, want: str) -> FlightError:
        return FlightError(f"{path}: {key}: must be {want}; not a flight.json cmpio wrote (fly again)")

    failures = flight.get("failures", [])
    if not isinstance(failures, list) or not all(isinstance(t, str) for t in failures):
        raise bad("failures", "a list of sentences")
    if "passed" in flight and not isinstance(flight["passed"], bool):
        raise bad("passed", "true or false")
    for key in ("arrival_spread_s", "phase_switch_s"):
        if flight.get(key) is not None and not is_finite_number(flight[key]):
            raise bad(key, "a finite number or null")
    if flight.get("plan_sha256") is not None and not isinstance(flight["plan_sha256"], str):
        raise bad("plan_sha256", "a string")
    uavs = flight.get("uavs", [])
    if not isinstance(uavs, list) or not all(isinstance(u, dict) and isinstance(u.get("name"), str) for u in uavs):
        raise bad("uavs", "a list of objects with a name")
    for i, u in enumerate(uavs):
        if "reached_target" in u and not isinstance(u["reached_target"], bool):
            raise bad(f"uavs[{i}].reached_target", "true or false")
        if u.get("failure") is not None and not isinstance(u["failure"], str):
            raise bad(f"uavs[{i}].failure", "a sentence or null")
        if u.get("arrival_time_s") is not None and not is_finite_number(u["arrival_time_s"]):
            raise bad(f"uavs[{i}].arrival_time_s", "a finite number or null")
    outputs = flight.get("outputs", {})
    if not isinstance(outputs, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in outputs.items()):
        raise bad("outputs", "an object of file name -> SHA-256")
    pairs = flight.get("pairs", [])
    if not isinstance(pairs, list) or not all(isinstance(q, dict) for q in pairs):
        raise bad("pairs", "a list of objects")


def _check_convergence(conv: dict[str, Any], path: Path) -> None:
    """convergence.json: {"uavs": {name: {"pio": [numbers], "cm-pio": [numbers]}}}."""
    uavs = conv.get("uavs", {})
    ok = isinstance(uavs, dict) and all(
        isinstance(curves, dict)
        and all(isinstance(v, list) and all(is_finite_number(x) for x in v) for v in curves.values())
        for curves in uavs.values()
    )
    if not ok:
        raise FlightError(
            f"{path}: uavs: must be an object of UAV name -> curves (lists of finite numbers); not a "
            "convergence.json cmpio wrote (cmpio run writes it)"
        )


FLIGHT_FILES = ("flight.json", "execution.json")  # a flight's report: a simulated flight's, or an execution's


def read_plan_folder(plan_dir: Path, flight_dir: Path | None = None) -> FlownFolder:
    """Read and check a plan folder; FlightError (one line) if it is not one or a file is unreadable.
    `flight_dir`: the folder of the flight to show (default: the plan folder's own JSBSim flight), a
    SITL flight's `DIR/ardupilot/` or an execution's `DIR/executions/<time>/`."""
    plan_dir = Path(plan_dir)
    flown = plan_dir if flight_dir is None else Path(flight_dir)
    if flight_dir is not None:
        if not flown.is_dir():
            raise FlightError(f"{flown}: no such flight folder (a SITL flight's DIR/ardupilot, an execution's folder)")
        if not any((flown / f).is_file() for f in FLIGHT_FILES):
            raise FlightError(f"{flown}: holds no flight.json or execution.json (not a flight's folder)")
    if not plan_dir.is_dir():
        raise FlightError(f"{plan_dir}: no such folder")
    if not (plan_dir / "plan.json").exists():
        raise FlightError(f"{plan_dir / 'plan.json'}: no such file (is {plan_dir} a plan folder?)")
    folder = PlanFolder(plan_dir, FlightError)
    flown_folder = folder if flown == plan_dir else PlanFolder(flown, FlightError)
    plan = folder.plan()
    scenario = folder.scenario(FlightError)
    waypoints = _read_waypoints(plan)
    report = next((f for f in FLIGHT_FILES if flown_folder.has(f)), "flight.json")
    flight = _read_json(flown_folder, report, required=False)
    if flight is not None:
        _check_flight(flight, flown / report)
    convergence = _read_json(folder, "convergence.json", required=False)
    if convergence is not None:
        _check_convergence(convergence, plan_dir / "convergence.json")
    stale = _flight_staleness(folder, flight, list(waypoints)) if flown == plan_dir else _stale(folder, flight)
    if stale is not None:
        flight = None
    trajectories = {}
    for name in waypoints if stale is None else ():
        path = flown / f"{name}.trajectory.csv"
        if path.exists():
            trajectories[name] = read_trajectory(path, name, flown_folder)
    return FlownFolder(
        path=plan_dir,
        scenario=scenario,
        plan=plan,
        waypoints_m=waypoints,
        trajectories=trajectories,
        flight=flight,
        convergence=convergence,
        stale_flight=stale,
        flight_dir=None if flight_dir is None else flown,
    )


# ---------------------------------------------------------------- derived quantities


@dataclass(frozen=True)
class PairSeparation:
    """Distance between two flown trajectories, sampled at `a`'s times where both are flying."""

    a: str
    b: str
    t_s: np.ndarray  # (n,)
    distance_m: np.ndarray  # (n,)

    @property
    def label(self) -> str:
        return f"{self.a}-{self.b}"


def pair_separations(folder: FlownFolder) -> list[PairSeparation]:
    """Every pair of flown trajectories; b is interpolated linearly onto a's sample times."""
    out = []
    names = [n for n in folder.names if n in folder.trajectories]
    for i, a in enumerate(names):
        ta, pa = folder.trajectories[a].t_s, folder.trajectories[a].xyz_m
        for b in names[i + 1 :]:
            tb, pb = folder.trajectories[b].t_s, folder.trajectories[b].xyz_m
            keep = (ta >= tb[0]) & (ta <= tb[-1])
            t = ta[keep]
            pb_at = np.column_stack([np.interp(t, tb, pb[:, k]) for k in range(3)])
            out.append(PairSeparation(a, b, t, np.linalg.norm(pa[keep] - pb_at, axis=1)))
    return out


@dataclass(frozen=True)
class Event:
    t_s: float
    level: str  # a Rerun TextLog level: "INFO", "WARN" or "ERROR"
    text: str


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index ranges [i, j) where `mask` (n,) is True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def flight_events(folder: FlownFolder, separations: list[PairSeparation]) -> list[Event]:
    """Waypoints reached (wp_seq changes), separation below D or d, arrivals and failed checks, by time."""
    events = []
    for name, tr in folder.trajectories.items():
        seq = tr.cols["wp_seq"]
        for k in np.flatnonzero(np.diff(seq) != 0) + 1:
            # wp_seq is MISSION_CURRENT: the mission item flown to; a change means the previous was reached.
            text = f"{name} reached mission item {int(seq[k - 1])}, now heading for {int(seq[k])}"
            events.append(Event(float(tr.t_s[k]), "INFO", text))
    c = folder.scenario.cooperation
    for sep in separations:
        need = folder.required_separation_m(sep.t_s)
        for i, j in _runs(sep.distance_m < need):
            k = i + int(np.argmin(sep.distance_m[i:j]))
            symbol = "D" if need[i] == c.early_separation_m else "d"
            events.append(
                Event(
                    float(sep.t_s[i]),
                    "WARN",
                    f"{sep.label} separation below {symbol} = {need[i]:g} m for "
                    f"{sep.t_s[j - 1] - sep.t_s[i]:.1f} s (minimum {sep.distance_m[k]:.0f} m "
                    f"at t = {sep.t_s[k]:.1f} s)",
                )
            )
    reports = {u.get("name"): u for u in (folder.flight or {}).get("uavs", []) if isinstance(u, dict)}
    for name, tr in folder.trajectories.items():
        rep = reports.get(name, {})
        t_arr = rep.get("arrival_time_s")
        if rep.get("reached_target") is False:
            why = f": {rep['failure']}" if isinstance(rep.get("failure"), str) and rep["failure"] else ""
            events.append(Event(float(tr.t_s[-1]), "ERROR", f"{name} did not reach its target{why}"))
        elif isinstance(t_arr, int | float) and np.isfinite(t_arr):
            events.append(Event(float(t_arr), "INFO", f"{name} arrived at its target at t = {t_arr:.1f} s"))
        else:
            events.append(Event(float(tr.t_s[-1]), "INFO", f"{name} trajectory ends at t = {tr.t_s[-1]:.1f} s"))
    if folder.flight is not None:
        t_end = max((float(tr.t_s[-1]) for tr in folder.trajectories.values()), default=0.0)
        for text in folder.flight.get("failures", []):
            events.append(Event(t_end, "ERROR", f"flight check failed: {text}"))
        verdict = folder.flight.get("passed")
        if isinstance(verdict, bool):
            spread = folder.flight.get("arrival_spread_s")
            spread_text = f", arrival spread {spread:.2f} s" if isinstance(spread, int | float) else ""
            events.append(
                Event(
                    t_end,
                    "INFO" if verdict else "ERROR",
                    f"flight checks {'passed' if verdict else 'FAILED'}{spread_text}",
                )
            )
    events.sort(key=lambda e: e.t_s)
    return events


# ---------------------------------------------------------------- the recording
