"""ArduPlane SITL flights in the scenario's world served per vehicle (terrain as SITL's ground, each
vehicle's wind where it flies: layers, zones): the table of issue 29's SITL part.

    python benchmarks/sitl_world.py --ardupilot PATH [--scenarios layered_plateau converging_5uav grid_8uav] \
        [--speedup 8] [--out runs/sitl_world] [--table-only]

Per scenario: `cmpio plan scenarios/S.toml --out OUT/S` (seed 1), then `cmpio fly OUT/S --engine ardupilot
--speedup N` (one fleet at a time), then one row from `OUT/S/ardupilot/flight.json`: arrival errors,
spread, the closest pair before and after the phase switch, seconds inside wind zones, the wind
PARAM_SETs and terrain sub-grids served per vehicle, the wall time, the verdict. `--table-only` prints
the rows of flights already in OUT. Writes the table to OUT/table.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENARIOS = ["layered_plateau", "converging_5uav", "grid_8uav"]
HEADER = (
    "| scenario | arrival errors s | spread s | closest pair before / after the phase switch, m | in a zone s | "
    "wind sets | terrain sub-grids | wall s | verdict |\n|---|---|---|---|---|---|---|---|---|"
)


def cmpio(*args: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cmpio.cli", *args], capture_output=True, text=True, env=env)


def row(name: str, d: dict, wall_s: float | None) -> str:
    errs = " / ".join("-" if u["arrival_error_s"] is None else f"{u['arrival_error_s']:+.2f}" for u in d["uavs"])
    early = min((p["min_early_m"] for p in d["pairs"] if p["min_early_m"] is not None), default=math.nan)
    late = min((p["min_late_m"] for p in d["pairs"] if p["min_late_m"] is not None), default=math.nan)
    zone = sum(sum(v or 0.0 for v in u["time_in_wind_zones_s"]) for u in d["uavs"])
    sets = d.get("wind_params_sent", {})
    grids = d.get("terrain_grids_served", {})
    wall = "-" if wall_s is None else f"{wall_s:.0f}"
    return (
        f"| {name} | {errs} | {d['arrival_spread_s']:.2f} | {early:.0f} / {late:.0f} | {zone:.1f} | "
        f"{min(sets.values(), default=0)}–{max(sets.values(), default=0)} | "
        f"{min(grids.values(), default=0)}–{max(grids.values(), default=0)} | {wall} | "
        f"{'passed' if d['passed'] else 'FAILED: ' + '; '.join(d['failures'])[:300]} |"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ardupilot", default=os.environ.get("CMPIO_ARDUPLANE"))
    ap.add_argument("--scenarios", nargs="+", default=DEFAULT_SCENARIOS)
    ap.add_argument("--speedup", type=int, default=8)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "sitl_world")
    ap.add_argument("--table-only", action="store_true")
    a = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    rows = []
    for name in a.scenarios:
        d = a.out / name
        wall = None
        if not a.table_only:
            if not a.ardupilot:
                print("give --ardupilot PATH or set CMPIO_ARDUPLANE", file=sys.stderr)
                return 2
            r = cmpio("plan", str(ROOT / "scenarios" / f"{name}.toml"), "--out", str(d), env=env)
            if r.returncode != 0:
                rows.append(f"| {name} | plan failed: {r.stdout.strip().splitlines()[-1:]} |")
                continue
            t = time.monotonic()
            cmpio(
                "fly", str(d), "--engine", "ardupilot", "--ardupilot", a.ardupilot, "--speedup", str(a.speedup), env=env
            )
            wall = time.monotonic() - t
        flight = d / "ardupilot" / "flight.json"
        if not flight.is_file():
            rows.append(f"| {name} | no SITL flight in {d} |")
            continue
        rows.append(row(name, json.loads(flight.read_text()), wall))
        print(rows[-1], flush=True)
    table = "\n".join([HEADER, *rows])
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "table.md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
