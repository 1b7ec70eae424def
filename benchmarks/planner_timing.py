"""Planning wall time on one core, serially (no other work on the machine): median over seeds.

python benchmarks/planner_timing.py [--seeds 10] [--scenarios plateau_3uav ...]

Then (`--process-runs N`, default 5, 0 to skip) the whole `cmpio plan scenarios/plateau_3uav.toml` process
N times, as a user runs it: wall time (start-up, imports, kernel loading, planning, writing) and the peak
resident memory of the child processes.

Every case runs in this one process: the first call of a scenario also builds its terrain envelope
(cached for the calls after it, planner/world/terrain.py) and, for the first CMA-ES plan, imports `cma`;
its time is printed on its own ("first call"), the median and max are over all seeds.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from planner.optimizer import DEFAULT_PLANNER
from planner.plan import plan_scenario
from planner.world.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
ALGORITHMS = ("pio", "cm-pio", DEFAULT_PLANNER)
TARGET_SCENARIO, TARGET_S = "plateau_3uav", 0.3  # the planner issue: a 3-UAV cooperative plan in 0.3 s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--scenarios", nargs="*", default=sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml")))
    ap.add_argument("--process-runs", type=int, default=5, help="runs of the whole `cmpio plan` process (0: none)")
    a = ap.parse_args()
    print(
        "| scenario | UAVs | mode | algorithm | evaluations | first call s | wall median s | wall max s "
        "| evaluations/s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    verdicts = []
    for name in a.scenarios:
        s = load_scenario(ROOT / "scenarios" / f"{name}.toml")
        one = s.__class__(**{**s.__dict__, "uavs": s.uavs[:1]})
        cases = [(one, "1 of them", False), (s, "all", False), (s, "all", True)]
        for sc, label, coop in cases:
            for alg in ALGORITHMS:
                walls, evals = [], 0
                for seed in range(a.seeds):
                    t0 = time.perf_counter()
                    r = plan_scenario(sc, alg, seed, coop)
                    walls.append(time.perf_counter() - t0)
                    evals = r.evaluations
                mode = "cooperative" if coop else "independent"
                if name == TARGET_SCENARIO and coop and alg == DEFAULT_PLANNER:
                    met = "met" if np.median(walls) <= TARGET_S else "not met"
                    verdicts.append(
                        f"{name}, {len(sc.uavs)} UAVs cooperative, {alg}: median {np.median(walls):.3f} s over "
                        f"{a.seeds} seeds in-process (target {TARGET_S} s: {met})"
                    )
                print(
                    f"| {s.name} | {len(sc.uavs)} ({label}) | {mode} | {alg} | {evals} | {walls[0]:.2f} | "
                    f"{np.median(walls):.2f} | {max(walls):.2f} | {evals / np.median(walls):,.0f} |",
                    flush=True,
                )
    for v in verdicts:
        print(f"\n{v}")
    if a.process_runs > 0:
        print(f"\n{plan_process_time(a.process_runs)}")


def plan_process_time(runs: int) -> str:
    """The whole `cmpio plan` process on plateau_3uav, `runs` times: median/min/max wall s, peak RSS."""
    exe = shutil.which("cmpio") or str(Path(sys.executable).with_name("cmpio"))
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):
            cmd = [exe, "plan", str(ROOT / "scenarios" / f"{TARGET_SCENARIO}.toml"), "--out", f"{tmp}/run{i}"]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            walls.append(time.perf_counter() - t0)
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # Linux: kB
    return (
        f"`cmpio plan scenarios/{TARGET_SCENARIO}.toml --out DIR`, the whole process: median {np.median(walls):.2f} s "
        f"(min {min(walls):.2f}, max {max(walls):.2f}) over {runs} runs, peak memory {peak_mb:.0f} MB"
    )


if __name__ == "__main__":
    main()
