"""The schedule, our JSBSim engine and the real ArduPlane flight code (SITL) side by side.

    python benchmarks/engines_compare.py --ardupilot PATH [--scenarios plateau_3uav ...] [--seed 1]
        [--algorithm route+cma] [--keep-schedule] [--out benchmarks/results/engines]

For each scenario: plan (cooperative, the planner's default algorithm unless --algorithm, the seed),
write the missions, fly them in JSBSim, then in ArduPlane SITL (all UAVs at once), and print per UAV
the planned arrival T, each engine's arrival and error, the difference between the engines, and per
waypoint the schedule's time beside both engines' (route clock: t = 0 when the UAV reaches its route
start). The flight.json of each engine is kept as flight-jsbsim.json / flight-ardupilot.json in the
run folder; the tables also go to OUT/engines.md (or engines-keep-schedule.md).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flightsim.ardupilot.engine import find_binary  # noqa: E402
from flightsim.engine import engine_named  # noqa: E402
from flightsim.fly import fly_plan_dir  # noqa: E402
from mission.export import export_missions  # noqa: E402
from planner.optimizer import DEFAULT_PLANNER, PLANNERS  # noqa: E402
from planner.plan import plan_scenario  # noqa: E402
from planner.world.dem import scenario_folder_files  # noqa: E402
from planner.world.scenario import load_scenario  # noqa: E402

SCENARIOS = ("plateau_3uav", "plateau_3uav_paper", "narrow_passage", "crossing_6uav")


def _f(x, nd=2):
    return "-" if x is None else f"{x:+.{nd}f}" if nd else f"{x:.0f}"


def _verdict(passed: bool) -> str:
    return "PASSED" if passed else "FAILED"


def run(name: str, seed: int, out: Path, binary: Path, keep: bool, speedup: int | None, algorithm: str) -> list[str]:
    scen = ROOT / "scenarios" / f"{name}.toml"
    d = out / name
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    scenario = load_scenario(scen)
    result = plan_scenario(scenario, algorithm=algorithm, seed=seed, cooperative=True)
    for file_name, data in scenario_folder_files(scen, scenario.terrain.dem):  # scenario.toml (+ its raster)
        (d / file_name).write_bytes(data)
    (d / "plan.json").write_text(json.dumps(result.to_dict()))
    lines = [
        f"### {name} (seed {seed}, {algorithm}, {'feasible' if result.feasible else 'INFEASIBLE'} plan, "
        f"T = {result.arrival_time_s:.1f} s)",
        "",
    ]
    export_missions(d)
    t = time.perf_counter()
    jsb = fly_plan_dir(d, progress=False, keep_schedule=keep)
    t_jsb = time.perf_counter() - t
    shutil.copy(d / "flight.json", d / "flight-jsbsim.json")
    t = time.perf_counter()
    sitl_engine = engine_named("ardupilot", binary=binary, speedup=speedup, progress=False)
    sitl = fly_plan_dir(d, progress=False, keep_schedule=keep, engine=sitl_engine)
    t_sitl = time.perf_counter() - t
    shutil.copy(d / "ardupilot" / "flight.json", d / "flight-ardupilot.json")
    fj = json.loads((d / "flight-jsbsim.json").read_text())
    fa = json.loads((d / "flight-ardupilot.json").read_text())
    ja = {u["name"]: u for u in fj["uavs"]}
    aa = {u["name"]: u for u in fa["uavs"]}
    lines += [
        "| UAV | T s | JSBSim arrival − T s | ArduPlane arrival − T s | ArduPlane − JSBSim s |",
        "|---|---|---|---|---|",
    ]
    for u in sitl.result.uavs:
        planned = sitl.planned_s[u.name]
        ej = None if ja[u.name]["arrival_time_s"] is None else ja[u.name]["arrival_time_s"] - planned
        ea = None if aa[u.name]["arrival_time_s"] is None else aa[u.name]["arrival_time_s"] - planned
        diff = None if ej is None or ea is None else ea - ej
        lines.append(f"| {u.name} | {planned:.1f} | {_f(ej)} | {_f(ea)} | {_f(diff)} |")
    lines += [
        "",
        f"spread: JSBSim {fj['arrival_spread_s']} s, ArduPlane {fa['arrival_spread_s']} s; smallest "
        f"separation: JSBSim {fj['min_separation_m']} m, ArduPlane {fa['min_separation_m']} m; "
        f"result: JSBSim {_verdict(jsb.passed)}, ArduPlane {_verdict(sitl.passed)}"
        f" (wall time {t_jsb:.0f} s and {t_sitl:.0f} s)",
        "",
    ]
    for f in fa["failures"]:
        lines.append(f"- ArduPlane: {f}")
    for f in fj["failures"]:
        lines.append(f"- JSBSim: {f}")
    lines += ["", "Per waypoint, flown − planned (s): JSBSim / ArduPlane", ""]
    wj = {n: {w["seq"]: w for w in v} for n, v in fj.get("waypoint_times", {}).items()}
    for name_u, rows in fa["waypoint_times"].items():
        cells = []
        for w in rows:
            fjw = wj.get(name_u, {}).get(w["seq"], {})
            dj = None if fjw.get("flown_s") is None else fjw["flown_s"] - w["predicted_s"]
            da = None if w["flown_s"] is None else w["flown_s"] - w["predicted_s"]
            cells.append(f"{w['seq']}@{w['predicted_s']:.0f}s {_f(dj, 1)}/{_f(da, 1)}")
        lines.append(f"- {name_u}: " + ", ".join(cells))
    lines.append("")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ardupilot", default=None, help="ArduPlane SITL binary (default: $CMPIO_ARDUPLANE)")
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--algorithm", choices=PLANNERS, default=DEFAULT_PLANNER)
    ap.add_argument("--keep-schedule", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "engines")
    ap.add_argument("--speedup", type=int, default=None, help="SITL speed-up (default: the engine's, 60 / n)")
    args = ap.parse_args()
    binary = find_binary(args.ardupilot)
    args.out.mkdir(parents=True, exist_ok=True)
    lines = [
        f"# Schedule vs JSBSim vs ArduPlane SITL ({'with' if args.keep_schedule else 'without'} schedule keeping)",
        "",
        f"`python benchmarks/engines_compare.py --seed {args.seed} --algorithm {args.algorithm}"
        f"{' --keep-schedule' if args.keep_schedule else ''}` (a section names its plan's algorithm; sections "
        "without one were planned with cm-pio)",
        "",
    ]
    md = args.out / ("engines-keep-schedule.md" if args.keep_schedule else "engines.md")
    sections = _sections(md.read_text()) if md.exists() else {}
    for name in args.scenarios:
        block = run(name, args.seed, args.out / "runs", binary, args.keep_schedule, args.speedup, args.algorithm)
        print("\n".join(block), flush=True)
        sections[name] = block
    # Scenarios not flown this time keep their earlier sections, in the bundled order.
    for name in sorted(sections, key=lambda n: (SCENARIOS.index(n) if n in SCENARIOS else len(SCENARIOS), n)):
        lines += sections[name]
    md.write_text("\n".join(lines) + "\n")
    print(f"written: {md}")


def _sections(text: str) -> dict[str, list[str]]:
    """The per-scenario blocks of an earlier engines.md ("### name (" up to the next one)."""
    out: dict[str, list[str]] = {}
    name = None
    for line in text.splitlines():
        if line.startswith("### "):
            name = line[4:].split(" (", 1)[0]
            out[name] = []
        if name is not None:
            out[name].append(line)
    return out


if __name__ == "__main__":
    main()
