"""`cmpio execute` on independently started ArduPlane SITL vehicles: the table of issue "fly it for real".

    python benchmarks/execute_sitl.py --ardupilot PATH [--scenarios plateau_3uav ...] \
        [--modes direct lossy wind] [--speedup 5] [--out runs/execute_sitl]

Per scenario: `cmpio plan` (seed 1, missions written), then per mode one flight of
tests/flightsim/groundstation/sitl_fleet.py inside a loopback-only network namespace, which starts one
`arduplane` per UAV as an operator would and hands `cmpio execute` only their connection strings:
- direct: `tcp:` links straight to the vehicles, SITL's wind = the forecast;
- lossy: through a relay that drops 10 % of the packets each way and delays the rest by 200 ms;
- wind: direct, SITL's wind 2 m/s stronger and 20 deg off the forecast (calm forecast: 2 m/s from
  020 deg), with schedule keeping (on by default in `cmpio execute`) to answer it.
Prints one row per flight: arrival errors, spread, the closest pair before and after the phase switch,
the verdict; and writes the table to OUT/table.md.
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
sys.path.insert(0, str(ROOT))

from flightsim.ardupilot.engine import _sitl_wind  # noqa: E402
from flightsim.groundstation.fleet_plan import load_fleet_plan  # noqa: E402

DEFAULT_SCENARIOS = ["plateau_3uav", "plateau_3uav_paper", "narrow_passage", "headwind_69n"]
HARNESS = ROOT / "tests" / "flightsim" / "groundstation" / "sitl_fleet.py"


def truth_wind(plan_dir: Path) -> tuple[float, float]:
    fleet = load_fleet_plan(plan_dir)
    w = _sitl_wind(fleet.scenario, list(fleet.uavs))
    if not w:
        return 2.0, 20.0
    return w["SIM_WIND_SPD"] + 2.0, (w["SIM_WIND_DIR"] + 20.0) % 360.0


def fly(plan_dir: Path, mode: str, binary: str, speedup: int, out: Path) -> dict:
    args = [
        sys.executable,
        str(HARNESS),
        str(plan_dir),
        "--binary",
        binary,
        "--out",
        str(out),
        "--speedup",
        str(speedup),
    ]
    args += ["--via", "lossy" if mode == "lossy" else "direct"]
    if mode == "wind":
        spd, frm = truth_wind(plan_dir)
        args += ["--wind", f"{spd:.2f}@{frm:.1f}"]
    inner = " ".join(f"'{a}'" for a in args)
    t = time.monotonic()
    r = subprocess.run(["unshare", "-n", "sh", "-c", f"ip link set lo up && {inner}"], capture_output=True, text=True)
    wall = time.monotonic() - t
    ex = out / "execution.json"
    if not ex.is_file():
        return {"error": (r.stdout + r.stderr).strip().splitlines()[-1:] or ["no output"], "wall_s": wall}
    d = json.loads(ex.read_text())
    d["wall_s"] = wall
    d["relay"] = [ln for ln in r.stdout.splitlines() if ln.startswith("relay ")]
    return d


def row(scenario: str, mode: str, d: dict) -> str:
    if "uavs" not in d:
        return f"| {scenario} | {mode} | - | - | - | - | {d.get('error')} |"
    errs = " / ".join("-" if u["arrival_error_s"] is None else f"{u['arrival_error_s']:+.2f}" for u in d["uavs"])
    early = min((p["min_early_m"] for p in d["pairs"] if p["min_early_m"] is not None), default=math.nan)
    late = min((p["min_late_m"] for p in d["pairs"] if p["min_late_m"] is not None), default=math.nan)
    spread = d.get("arrival_spread_s")
    verdict = "PASSED" if d.get("passed") else "FAILED: " + "; ".join(d.get("failures", []))[:200]
    return (
        f"| {scenario} | {mode} | {errs} | {'-' if spread is None else f'{spread:.2f}'} | {early:.0f} | {late:.0f} "
        f"| {verdict} ({d['wall_s']:.0f} s wall) |"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ardupilot", default=os.environ.get("CMPIO_ARDUPLANE"))
    ap.add_argument(
        "--scenarios", nargs="*", default=["plateau_3uav", "plateau_3uav_paper", "narrow_passage", "headwind_69n"]
    )
    ap.add_argument("--modes", nargs="*", default=["direct", "lossy", "wind"])
    ap.add_argument("--speedup", type=int, default=5)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "execute_sitl")
    args = ap.parse_args()
    if not args.ardupilot:
        sys.exit("give --ardupilot PATH or CMPIO_ARDUPLANE")
    lines = [
        "| scenario | mode | arrival error s (per UAV) | spread s | min sep before 80 % m | min sep after m "
        "| verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    for s in args.scenarios:
        plan_dir = args.out / s
        if not (plan_dir / "plan.json").is_file():
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "cmpio.cli",
                    "plan",
                    str(ROOT / "scenarios" / f"{s}.toml"),
                    "--out",
                    str(plan_dir),
                ],
                check=True,
                capture_output=True,
            )
        for mode in args.modes:
            d = fly(plan_dir, mode, args.ardupilot, args.speedup, plan_dir / f"exec-{mode}")
            lines.append(row(s, mode, d))
            print(lines[-1], flush=True)
    (args.out / "table.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
