"""Time to write the Rerun replay of a synthetic flight, and the file's size.

    python benchmarks/replay_bench.py [--minutes 10] [--repeat 5]

The plan folder is the one the tests use (tests/flightsim/replay_fixtures.py): the paper scenario,
3 UAVs, trajectories at 10 Hz. `write_replay` is timed end to end (reading the folder, the terrain
mesh, every send_columns call, the file's footer and the rename); the table gives the first call (which
pays Rerun's one-off start-up in the process), the median and the fastest of the repeats.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from flightsim.plan_folder import read_plan_folder
from flightsim.replay import write_replay
from tests.flightsim.replay_fixtures import make_plan_folder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="flight duration (default 10)")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs (default 5)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = make_plan_folder(Path(tmp) / "plan", duration_s=60.0 * args.minutes)
        trajectories = read_plan_folder(folder).trajectories
        rows = sum(len(t.t_s) for t in trajectories.values())
        read_s, write_s = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            read_plan_folder(folder)
            t1 = time.perf_counter()
            out = write_replay(folder)
            t2 = time.perf_counter()
            read_s.append(t1 - t0)
            write_s.append(t2 - t1)
        size_mb = out.stat().st_size / 1e6
    print(
        f"{'flight':>8} {'UAVs':>5} {'rows':>7} {'read folder (s)':>16} {'write_replay first (s)':>23} "
        f"{'median (s)':>11} {'min (s)':>8} {'replay.rrd (MB)':>16}"
    )
    print(
        f"{args.minutes:>6g} m {len(trajectories):>5} {rows:>7} {statistics.median(read_s):>16.3f} "
        f"{write_s[0]:>23.3f} {statistics.median(write_s):>11.3f} {min(write_s):>8.3f} {size_mb:>16.2f}"
    )


if __name__ == "__main__":
    main()
