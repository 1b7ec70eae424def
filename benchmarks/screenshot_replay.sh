#!/usr/bin/env bash
# A screenshot of the real Rerun viewer showing DIR/replay.rrd, rendered headless on the CPU.
#
#   benchmarks/screenshot_replay.sh DIR OUT.png [TIME_S]
#
# DIR is a plan folder; its replay.rrd is written first if it is missing. TIME_S is the sim_time
# shown (default: 40 % of the flight, so the trails are visible). Needs software Vulkan:
#   apt-get update && apt-get install -y mesa-vulkan-drivers
# The viewer is started headless on a free local port and driven with rerun.experimental.ViewerClient
# (open the file, wait until it has loaded, set the time, pause, save the screenshot), because
# `rerun --screenshot-to` captures right after playback starts, before the plots have loaded.
set -euo pipefail

if [ $# -lt 2 ] || [ $# -gt 3 ]; then
    echo "usage: $0 DIR OUT.png [TIME_S]" >&2
    exit 2
fi
DIR=$1
OUT=$2
TIME_S=${3:-}
REPO=$(cd "$(dirname "$0")/.." && pwd)
export PYTHONPATH="$REPO${PYTHONPATH:+:$PYTHONPATH}"
command -v rerun >/dev/null || { echo "$0: the rerun executable is not on PATH (pip install rerun-sdk)" >&2; exit 1; }

if [ ! -f "$DIR/replay.rrd" ]; then
    python -c 'import sys; from pathlib import Path; from flightsim.replay import write_replay
print(write_replay(Path(sys.argv[1])))' "$DIR"
fi

PORT=$(python -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
LOG=$(mktemp "${TMPDIR:-/tmp}/rerun_viewer.XXXXXX.log")
# setsid: the viewer gets its own process group, so the trap ends it and the children it spawns.
setsid rerun --headless --bind 127.0.0.1 --port "$PORT" --window-size 1600x900 >"$LOG" 2>&1 &
VIEWER=$!
trap 'kill -- -"$VIEWER" 2>/dev/null || true; rm -f "$LOG"' EXIT

python - "$PORT" "$DIR/replay.rrd" "$OUT" "$TIME_S" <<'EOF'
import sys
import time
from pathlib import Path

from rerun.experimental import ViewerClient

port, rrd, out, time_s = sys.argv[1], Path(sys.argv[2]).resolve(), Path(sys.argv[3]), sys.argv[4]
deadline = time.monotonic() + 60.0
client = None
while client is None:
    try:
        client = ViewerClient(f"rerun+http://127.0.0.1:{port}/proxy")
        client.get_state()
    except Exception:  # the viewer is still starting
        client = None
        if time.monotonic() > deadline:
            sys.exit(f"no headless viewer answered on port {port}")
        time.sleep(0.3)
client.open(str(rrd))
while True:
    state = client.get_state()
    timelines = [t for r in state.recordings for t in r.timelines if t.name == "sim_time"]
    if timelines and not state.loading:
        break
    if time.monotonic() > deadline:
        sys.exit(f"{rrd}: the viewer did not finish loading it (is there a sim_time timeline?)")
    time.sleep(0.3)
span = timelines[0]
t = float(time_s) if time_s else (span.start + 0.4 * (span.end - span.start)) / 1e9
client.set_time("sim_time", duration=t, play_state="paused")
time.sleep(6.0)  # let the software renderer draw a few frames and the start-up notifications fade
out.parent.mkdir(parents=True, exist_ok=True)
client.save_screenshot(str(out.resolve()))
print(f"{out}: screenshot of {rrd} at sim_time {t:.1f} s")
EOF
