"""Monte Carlo throughput per executor: runs per second on the local pool and on a Dask LocalCluster.

Plans and exports a bundled scenario (cmpio plan + mission, seed 1) into a temporary folder, then flies
the same Monte Carlo runs 1..N (seed 0, the draws of `cmpio fly --runs N+1`) through each executor's
one call (executors/, as `cmpio fly` does), and prints per executor the start-up time, the wall time
of the runs, runs per second and whether the per-run results are identical to the local pool's.

    python benchmarks/executor_bench.py [--scenario scenarios/plateau_3uav.toml] [--runs 8]
        [--workers 2] [--scheduler tcp://host:8786] [--out benchmarks/results/executors]

`--scheduler` adds an existing cluster to the table. On this 2-core machine the LocalCluster has 2
worker processes of 1 thread each, so it measures Dask's overhead over the local pool, not a gain.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from executors import open_executor  # noqa: E402
from flightsim.monte_carlo_flights import MonteCarloInputs, fly_monte_carlo_run  # noqa: E402
from flightsim.monte_carlo_tracks import tracks_json  # noqa: E402
from flightsim.plan_inputs import PlanInputs  # noqa: E402
from flightsim.simulate import LOITER_CHECK_S  # noqa: E402


def _plan(scenario: str, folder: Path) -> None:
    from click.testing import CliRunner

    from cmpio.cli import cli

    for args in (["plan", scenario, "--out", str(folder)], ["mission", str(folder)]):
        res = CliRunner().invoke(cli, args)
        if res.exit_code != 0:
            raise SystemExit(f"cmpio {' '.join(args)} failed: {res.output}")


def _fly(executor, shared: MonteCarloInputs, runs: int) -> tuple[float, dict]:
    seqs = np.random.SeedSequence(0).spawn(runs + 1)
    items = {k: (k, seqs[k]) for k in range(1, runs + 1)}
    t0 = time.perf_counter()
    out = {
        k: (r[0].to_json(), tracks_json(r[1])) for k, r in executor.map_unordered(fly_monte_carlo_run, shared, items)
    }
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="scenarios/plateau_3uav.toml")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--out", type=Path, default=None, help="folder for executors.md")
    a = ap.parse_args()
    from distributed import LocalCluster

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "plan"
        _plan(a.scenario, folder)
        shared = MonteCarloInputs(PlanInputs.read(folder), None, 1.0, LOITER_CHECK_S, False)
        t0 = time.perf_counter()
        with open_executor(None, a.workers) as ex:
            up = time.perf_counter() - t0
            wall, ref = _fly(ex, shared, a.runs)
        rows.append((ex.description, up, wall, True))
        t0 = time.perf_counter()
        with (
            LocalCluster(
                n_workers=a.workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
            ) as cluster,
            open_executor(cluster.scheduler_address) as ex,
        ):
            up = time.perf_counter() - t0
            wall, got = _fly(ex, shared, a.runs)
            rows.append((f"Dask LocalCluster, {a.workers} worker processes x 1 thread", up, wall, got == ref))
        if a.scheduler:
            t0 = time.perf_counter()
            with open_executor(a.scheduler) as ex:
                up = time.perf_counter() - t0
                wall, got = _fly(ex, shared, a.runs)
            rows.append((ex.description, up, wall, got == ref))
    lines = [
        "# Monte Carlo executors\n",
        f"Command: `python benchmarks/executor_bench.py --scenario {a.scenario} --runs {a.runs} "
        f"--workers {a.workers}`  ",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; {a.runs} Monte Carlo runs of the seed-1 plan (JSBSim, 3 UAVs each).\n",
        "| executor | start-up s | runs wall s | runs/s | same results as the local pool |",
        "|---|---:|---:|---:|---|",
    ]
    lines += [f"| {d} | {u:.1f} | {w:.1f} | {a.runs / w:.3f} | {'yes' if same else 'NO'} |" for d, u, w, same in rows]
    text = "\n".join(lines)
    print(text)
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "executors.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
