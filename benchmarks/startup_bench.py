"""`cmpio plan` as a whole process against `python -c "import numpy, scipy.spatial"`, in turn, in one run.

The issue's yardstick: `cmpio plan scenarios/plateau_3uav.toml` in at most 3 x the time of importing
numpy and scipy.spatial, pair by pair, and under 1.5 s on a quiet 2-core machine. Each command runs
as a child process (A B A B ... after one warm-up of each); its wall time is taken around it and its
CPU time (user + sys) from the kernel's accounting of the finished child (os.wait4), so a shared
machine's load shows as wall time above CPU time. Also printed: the medians of timing.json's
start-up, one-off and planning figures, and the same plan with the kernels forced on
(`CMPIO_KERNELS=always`) and off (`CMPIO_KERNELS=0`), which must write the same plan.json.

    python benchmarks/startup_bench.py [--scenario scenarios/plateau_3uav.toml] [-n 7]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
REFERENCE = [sys.executable, "-c", "import numpy, scipy.spatial"]


def timed(cmd: list[str], env: dict | None = None) -> tuple[float, float]:
    """(wall s, CPU s) of one child process."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode not in (0, 3):  # 3: infeasible, still a whole plan
        sys.exit(f"{' '.join(cmd)}: exit status {p.returncode}")
    return wall, usage.ru_utime + usage.ru_stime


def med(xs: list[float]) -> float:
    return statistics.median(xs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(REPO / "scenarios" / "plateau_3uav.toml"))
    ap.add_argument("-n", type=int, default=7, help="counted pairs")
    args = ap.parse_args()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    from benchmarks.bytecode import cache_bytecode

    print(cache_bytecode(REPO), flush=True)  # the timed `cmpio plan` reads it, as a user's does
    with tempfile.TemporaryDirectory(prefix="cmpio-startup-") as tmp:
        out = Path(tmp) / "p"

        def plan() -> list[str]:
            return [sys.executable, "-m", "cmpio.cli", "plan", args.scenario, "--out", str(out)]

        timed(plan(), env)  # warm-up: page cache, the slope bound into the user cache
        timed(REFERENCE)
        a, b, timing = [], [], []
        for _ in range(args.n):
            a.append(timed(plan(), env))
            b.append(timed(REFERENCE))
            timing.append(json.loads((out / "timing.json").read_text()))
        plan_digest = hashlib.sha256((out / "plan.json").read_bytes()).hexdigest()
        kernels = {}
        for mode in ("0", "always"):
            runs = [timed(plan(), {**env, "CMPIO_KERNELS": mode}) for _ in range(max(3, args.n // 2))]
            t = json.loads((out / "timing.json").read_text())
            same = hashlib.sha256((out / "plan.json").read_bytes()).hexdigest() == plan_digest
            kernels[mode] = (runs, t, same)
    load = os.getloadavg()
    name = Path(args.scenario).name
    print(f"cmpio plan {name} (A) against python -c 'import numpy, scipy.spatial' (B), {args.n} pairs in turn")
    print(
        f"load average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; cores usable: {len(os.sched_getaffinity(0))}"
    )
    print(f"{'':>10} {'min':>7} {'median':>7} {'max':>7}")
    for label, xs in (
        ("A wall s", [w for w, _ in a]),
        ("A cpu s", [c for _, c in a]),
        ("B wall s", [w for w, _ in b]),
        ("B cpu s", [c for _, c in b]),
        ("A/B wall", [x[0] / y[0] for x, y in zip(a, b, strict=True)]),
        ("A/B cpu", [x[1] / y[1] for x, y in zip(a, b, strict=True)]),
    ):
        print(f"{label:>10} {min(xs):>7.3f} {med(xs):>7.3f} {max(xs):>7.3f}")
    print(
        "timing.json medians: "
        + ", ".join(f"{k} {med([t[k] for t in timing]):.3f}" for k in ("startup_s", "one_off_s", "planning_wall_s"))
    )
    print(f"kernels chosen for this plan: {timing[-1]['compiled_kernels']}")
    for mode, label in (("0", "numpy (CMPIO_KERNELS=0)"), ("always", "compiled (CMPIO_KERNELS=always)")):
        runs, t, same = kernels[mode]
        print(
            f"  {label:<32} wall median {med([w for w, _ in runs]):.3f} s, cpu {med([c for _, c in runs]):.3f} s; "
            f"one-off {t['one_off_s']:.3f} s, planning {t['planning_wall_s']:.3f} s; "
            f"same plan.json: {'yes' if same else 'NO'}"
        )


if __name__ == "__main__":
    main()
