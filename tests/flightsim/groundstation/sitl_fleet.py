"""Start ArduPlane SITL vehicles as an operator would (`sim_vehicle.py`-style: one folder each, its own
instance number, ArduPilot's default parameters for the airframe, the UAV's `.parm`), then hand
`cmpio execute` nothing but their connection strings. Run inside a loopback-only network namespace:

    unshare -n sh -c 'ip link set lo up; python tests/flightsim/groundstation/sitl_fleet.py PLAN_DIR \
        --binary arduplane --out EXEC_DIR [--via direct|mavproxy|lossy] [--wind 5@110] [--speedup 5] \
        [--silence UAV1@100:60] [--kill UAV2@150]'

- `--via direct`: `--link UAVn=tcp:127.0.0.1:<5760 + 10 i>`;
- `--via mavproxy`: one `mavproxy.py --master tcp:... --out udp:127.0.0.1:<14550 + 10 i>` per vehicle,
  cmpio on `udpin:` (a router between the vehicle and the ground station);
- `--via lossy`: a relay of our own between each vehicle (TCP) and cmpio (UDP) that drops `--loss`
  of the packets in each direction and delays the rest by `--delay-s`; `--via relay`: the same
  relay without loss or delay;
- `--via UAV1=direct,UAV2=mavproxy,UAV3=lossy`: one way per UAV;
- `--silence UAV@SEQ:D`: that UAV's relay passes nothing for D wall seconds once the vehicle reports
  mission item SEQ or later (a link that goes quiet mid-route);
- `--kill UAV@SEQ`: that vehicle's arduplane process is killed once it reports item SEQ or later
  (a vehicle lost; its link must be a relay, which watches its MISSION_CURRENT).
The vehicles' own wind (`--wind SPEED@FROM`) is SITL's SIM_WIND, set like any SITL parameter.
Prints cmpio's exit status; cmpio's output goes to OUT/cmpio.out.
"""

from __future__ import annotations

import argparse
import os
import random
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT))

from pymavlink import mavutil  # noqa: E402

from flightsim.ardupilot.engine import (  # noqa: E402
    SITL_MODEL,
    SITL_PARAMS,
    SITL_START_TIME_UNIX,
    default_params,
    sitl_wind_params,
)
from flightsim.groundstation.fleet_plan import load_fleet_plan  # noqa: E402


class LossyRelay(threading.Thread):
    """Vehicle TCP <-> ground-station UDP, MAVLink packet by packet: each packet dropped with
    probability `loss`, the others delivered `delay_s` later; nothing at all while silenced."""

    def __init__(self, tcp_port: int, udp_port: int, loss: float, delay_s: float, seed: int) -> None:
        super().__init__(daemon=True)
        self.veh = mavutil.mavlink_connection(f"tcp:127.0.0.1:{tcp_port}", source_system=254, retries=50)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gcs = ("127.0.0.1", udp_port)
        self.loss, self.delay = loss, delay_s
        self.rng = random.Random(seed)
        self.silent_until = 0.0
        self.queue: list[tuple[float, str, bytes]] = []
        self.halt = False
        self.parser = mavutil.mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.dropped = self.passed = 0
        self.seq = 0  # the vehicle's MISSION_CURRENT
        self.silence_at: tuple[int, float] | None = None  # (seq, wall seconds)
        self.silenced = False

    def run(self) -> None:
        self.sock.setblocking(False)
        self.sock.bind(("127.0.0.1", 0))
        while not self.halt:
            now = time.monotonic()
            msg = self.veh.recv_msg()
            if msg is not None and msg.get_type() != "BAD_DATA":
                if msg.get_type() == "MISSION_CURRENT":
                    self.seq = msg.seq
                    if self.silence_at and not self.silenced and self.seq >= self.silence_at[0]:
                        self.silenced = True
                        self.silent_until = now + self.silence_at[1]
                        print(f"silenced at item {self.seq} for {self.silence_at[1]:g} s", flush=True)
                self._put(now, "up", msg.get_msgbuf())
            try:
                data, _ = self.sock.recvfrom(4096)
                for m in self.parser.parse_buffer(data) or []:
                    self._put(now, "down", m.get_msgbuf())
            except BlockingIOError:
                pass
            due = [q for q in self.queue if q[0] <= now]
            self.queue = [q for q in self.queue if q[0] > now]
            for _, way, buf in due:
                if way == "up":
                    self.sock.sendto(buf, self.gcs)
                else:
                    self.veh.write(buf)
            if msg is None and not due:
                time.sleep(0.001)

    def _put(self, now: float, way: str, buf: bytes) -> None:
        if now < self.silent_until or self.rng.random() < self.loss:
            self.dropped += 1
            return
        self.passed += 1
        self.queue.append((now + self.delay, way, buf))


def _at(spec: str | None) -> tuple[str, int, float] | None:
    if not spec:
        return None
    name, _, rest = spec.partition("@")
    seq, _, d = rest.partition(":")
    return name, int(seq), float(d or 0)


def _ways(via: str, names: list[str]) -> dict[str, str]:
    if "=" not in via:
        return dict.fromkeys(names, via)
    ways = dict(kv.split("=") for kv in via.split(","))
    return {n: ways.get(n, "direct") for n in names}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("plan_dir", type=Path)
    ap.add_argument("--binary", required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--via", default="direct", help="direct, mavproxy, lossy, relay, or UAV=way,...")
    ap.add_argument("--wind", default=None)
    ap.add_argument("--speedup", type=int, default=5)
    ap.add_argument("--loss", type=float, default=0.10)
    ap.add_argument("--delay-s", type=float, default=0.2)
    ap.add_argument("--silence", default=None)
    ap.add_argument("--kill", default=None)
    ap.add_argument("--extra", action="append", default=[], help="one more option for cmpio execute (repeat)")
    args = ap.parse_args()
    fleet = load_fleet_plan(args.plan_dir)
    binary = Path(args.binary)
    defaults = default_params(binary)
    args.out.mkdir(parents=True, exist_ok=True)
    truth = None
    if args.wind:
        spd, _, frm = args.wind.partition("@")
        truth = (float(spd), float(frm))
    # the forecast's wind unless the truth is given (a forecast error)
    sitl_params = {**SITL_PARAMS, **sitl_wind_params(fleet.scenario, fleet.uavs, truth)}
    procs, helpers, relays, links = {}, [], {}, []
    try:
        for u in fleet.uavs:
            folder = args.out / "vehicles" / u.name
            folder.mkdir(parents=True, exist_ok=True)
            script = args.plan_dir / f"{u.name}.lua"  # on-board timing (cmpio mission --onboard)
            if script.is_file():
                (folder / "scripts").mkdir(exist_ok=True)
                (folder / "scripts" / script.name).write_bytes(script.read_bytes())
            over = folder / "sitl.parm"
            over.write_text("".join(f"{k} {v}\n" for k, v in sitl_params.items()))
            home = u.mission.items[0]
            cmd = [
                str(binary),
                "-w",
                "--model",
                SITL_MODEL,
                "--speedup",
                str(args.speedup),
                "-I",
                str(u.index),
                "--sysid",
                str(u.sysid),
                "--home",
                f"{home.lat_deg:.8f},{home.lon_deg:.8f},{u.mission.home_alt_amsl_m:.3f},{u.runway_heading_deg:.1f}",
                "--defaults",
                ",".join([*map(str, defaults), str(u.parm_path), str(over)]),
                "--start-time",
                str(SITL_START_TIME_UNIX),
            ]
            procs[u.name] = subprocess.Popen(
                cmd,
                cwd=folder,
                stdout=open(folder / "sitl.out", "wb"),  # noqa: SIM115 (the child holds it)
                stderr=subprocess.STDOUT,
            )
        time.sleep(1.0)
        ways = _ways(args.via, [u.name for u in fleet.uavs])
        silence, kill = _at(args.silence), _at(args.kill)
        for u in fleet.uavs:
            tcp = 5760 + 10 * u.index
            udp = 14550 + 10 * u.index
            way = ways[u.name]
            if way == "direct":
                links.append(f"{u.name}=tcp:127.0.0.1:{tcp}")
            elif way == "mavproxy":
                log = open(args.out / f"mavproxy-{u.name}.out", "wb")  # noqa: SIM115
                helpers.append(
                    subprocess.Popen(
                        [
                            sys.executable,
                            "-m",
                            "MAVProxy.mavproxy",
                            f"--master=tcp:127.0.0.1:{tcp}",
                            f"--out=udp:127.0.0.1:{udp}",
                            "--daemon",
                            "--non-interactive",
                            f"--state-basedir={args.out}",
                            f"--logfile={args.out / f'mavproxy-{u.name}.tlog'}",
                        ],
                        stdout=log,
                        stderr=subprocess.STDOUT,
                        stdin=subprocess.DEVNULL,
                    )
                )
                links.append(f"{u.name}=udpin:127.0.0.1:{udp}")
            else:
                lossy = way == "lossy"
                r = LossyRelay(tcp, udp, args.loss if lossy else 0.0, args.delay_s if lossy else 0.0, seed=u.index)
                if silence and silence[0] == u.name:
                    r.silence_at = (silence[1], silence[2])
                relays[u.name] = r
                r.start()
                links.append(f"{u.name}=udpin:127.0.0.1:{udp}")
        cmd = [sys.executable, "-m", "cmpio.cli", "execute", str(args.plan_dir), "--yes", "--out", str(args.out)]
        for link in links:
            cmd += ["--link", link]
        cmd += ["--max-clock-skew", "600", *args.extra]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
        gs = subprocess.Popen(cmd, stdout=open(args.out / "cmpio.out", "wb"), stderr=subprocess.STDOUT, env=env)  # noqa: SIM115
        while gs.poll() is None:
            if kill and relays[kill[0]].seq >= kill[1]:
                procs[kill[0]].kill()
                print(f"killed {kill[0]} at item {relays[kill[0]].seq}", flush=True)
                kill = None
            time.sleep(0.2)
        for name, r in relays.items():
            print(f"relay {name}: passed {r.passed}, dropped {r.dropped}", flush=True)
        print(f"cmpio exit {gs.returncode}", flush=True)
        return gs.returncode
    finally:
        for r in relays.values():
            r.halt = True
        for p in [*helpers, *procs.values()]:
            if p.poll() is None:
                p.terminate()
        for p in [*helpers, *procs.values()]:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


if __name__ == "__main__":
    sys.exit(main())
