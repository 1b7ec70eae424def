"""`cmpio fly --runs N` on K workers against one worker: whole-command wall time, in turn, in one run.

Plans a bundled scenario once (`cmpio plan`, seed 1) into a temporary folder, copies it per worker
count, then runs `cmpio fly FOLDER --runs N --workers K` as a subprocess for every K in turn
(K1, K2, ..., K1, K2, ...: a shared machine's drift falls on both), checks that every worker count
wrote the same monte_carlo.csv and flight.json bytes, and prints each command's wall times, their
median, the median's ratio to the first K, and the CPU time of the command with its pool (os.wait4: on
a machine shared with other work, wall time above CPU time / K says the pool did not get its cores)
and its ratio to the first K's (above 1: the same runs cost more CPU flown several at once).
The issue's target: `--runs 8 --workers 2` in at most 0.6 x `--workers 1` on a 2-core machine.

    python benchmarks/workers_bench.py [--scenario scenarios/plateau_3uav.toml] [--runs 8]
        [--workers 1 2] [--repeat 2]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _burn(n: int) -> int:
    total = 0
    for i in range(n):
        total += i
    return total


def parallelism(n: int = 20_000_000) -> float:
    """How many cores two CPU-bound processes get at once right now: the wall time of two pieces of
    work in one process over their wall time in two (2.0 on an idle 2-core machine, 1.0 when others'
    work leaves no second core). Printed beside the flights, which cannot beat it."""
    from multiprocessing import Pool

    walls = {}
    for k in (1, 2):
        t0 = time.perf_counter()
        with Pool(k) as pool:
            pool.map(_burn, [n, n])
        walls[k] = time.perf_counter() - t0
    return walls[1] / walls[2]


def _cmpio(*args: str) -> tuple[int, str, float]:
    """(exit status, stderr, CPU s of the command and the pool processes it waited for: os.wait4)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    with tempfile.TemporaryFile() as err:
        p = subprocess.Popen([sys.executable, "-m", "cmpio.cli", *args], stdout=subprocess.DEVNULL, stderr=err, env=env)
        _, status, usage = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        return p.returncode, err.read().decode(errors="replace"), usage.ru_utime + usage.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(REPO / "scenarios" / "plateau_3uav.toml"))
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=2, help="times each worker count runs (in turn)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="cmpio-workers-") as tmp:
        base = Path(tmp) / "plan"
        status, err, _ = _cmpio("plan", args.scenario, "--out", str(base), "--seed", "1")
        if status != 0:
            sys.exit(f"cmpio plan failed: {err.strip()}")
        walls: dict[int, list[float]] = {k: [] for k in args.workers}
        cpus: dict[int, list[float]] = {k: [] for k in args.workers}
        digests: dict[int, set[str]] = {k: set() for k in args.workers}
        cores_free = [parallelism()]
        for rep in range(args.repeat):
            for k in args.workers:
                d = Path(tmp) / f"w{k}-{rep}"
                shutil.copytree(base, d, ignore=shutil.ignore_patterns(".cmpio.lock"))
                t0 = time.perf_counter()
                status, err, cpu = _cmpio("fly", str(d), "--runs", str(args.runs), "--workers", str(k))
                walls[k].append(time.perf_counter() - t0)
                cpus[k].append(cpu)
                if status not in (0, 4):  # 4: a flight check failed, the outputs are written
                    sys.exit(f"cmpio fly --workers {k} failed ({status}): {err.strip()[-400:]}")
                h = hashlib.sha256()
                for name in ("monte_carlo.csv", "flight.json"):
                    h.update((d / name).read_bytes())
                digests[k].add(h.hexdigest())
                print(f"  repeat {rep}: --workers {k}: {walls[k][-1]:.1f} s wall, {cpu:.1f} s CPU", flush=True)
            cores_free.append(parallelism())
        load = os.getloadavg()
        print(
            f"\ncmpio fly {Path(args.scenario).name} --runs {args.runs}; cores usable: {len(os.sched_getaffinity(0))}"
        )
        print(f"load average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
        print(
            f"{'workers':>8} {'wall s (each)':>24} {'median s':>9} {'ratio':>6} {'CPU s median':>13} {'CPU ratio':>9}"
        )
        ref = statistics.median(walls[args.workers[0]])
        ref_cpu = statistics.median(cpus[args.workers[0]])
        for k in args.workers:
            med, cpu = statistics.median(walls[k]), statistics.median(cpus[k])
            each = " ".join(f"{w:.1f}" for w in walls[k])
            print(f"{k:>8} {each:>24} {med:>9.1f} {med / ref:>6.2f} {cpu:>13.1f} {cpu / ref_cpu:>9.2f}")
        # The same runs cost more CPU when several fly at once (CPU ratio > 1) if they slow each other down
        # (shared caches, a host that gives the two virtual cores one physical core): then the wall ratio
        # cannot reach 1/K however little of the command is serial.
        pairs = [b / a for a, b in zip(walls[args.workers[0]], walls[args.workers[-1]], strict=True)]
        print(
            f"pair by pair, --workers {args.workers[-1]} / --workers {args.workers[0]}: "
            + " ".join(f"{p:.2f}" for p in pairs)
            + "; CPU: "
            + " ".join(f"{b / a:.2f}" for a, b in zip(cpus[args.workers[0]], cpus[args.workers[-1]], strict=True))
        )
        print(
            "cores two CPU-bound processes got at once, before and after each round: "
            + " ".join(f"{c:.2f}" for c in cores_free)
            + " (2.00 on an idle 2-core machine)"
        )
        same = len(set().union(*digests.values())) == 1
        print(f"monte_carlo.csv and flight.json identical for every worker count: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
