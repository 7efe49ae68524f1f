#!/usr/bin/env bash
# MAVLink benchmark (release build): a pymavlink autopilot (tests/data/mavlink_peer.py) plays a
# capture at real time, 200 Hz IMU, into `heliwind run --mavlink`, and a pymavlink ground station
# records what heliwind-downlink sends. Prints the latency from the autopilot sending HIGHRES_IMU
# to the ground station receiving the WIND_COV of that sample's time (both peers on this
# machine, one clock), and the CPU time of sensor-bridge and heliwind-downlink over the flight.
# Usage: scripts/bench-mavlink.sh [SECONDS] [OUT_DIR]   (default 60 s of flight)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
out=${2:-target/bench-mavlink}
mkdir -p "$out"
cargo build --release --bins --quiet
bin=target/release
env=target/bench-pyenv
if ! cmp -s tests/requirements.txt "$env/requirements.txt" 2>/dev/null; then
  rm -rf "$env"
  python3 -m venv "$env"
  "$env/bin/pip" install --quiet -r tests/requirements.txt
  cp tests/requirements.txt "$env/requirements.txt"
fi
py="$env/bin/python"
minutes=$(( (seconds + 59) / 60 ))
"$bin/heliwind" sim paper-closed --seed 1 --minutes "$minutes" --out "$out/capture.mcap"
cat vehicles/r50-hover.toml tests/data/mavlink-table.toml > "$out/vehicle.toml"

port() { "$py" -c 'import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
ap_port=$(port)
gcs_port=$(port)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT

"$py" tests/data/mavlink_peer.py gcs --listen "udpin:127.0.0.1:$gcs_port" --out "$out/gcs.jsonl" \
  --duration $((seconds + 60)) > "$out/gcs.out" &
pids+=($!)
"$bin/heliwind" run --namespace "bench-mavlink-$$" --vehicle "$out/vehicle.toml" \
  --mavlink "udpin:127.0.0.1:$ap_port" --downlink "udpout:127.0.0.1:$gcs_port" \
  --out "$out/log.mcap" > "$out/run.out" 2> "$out/run.err" &
run=$!
pids+=("$run")
sleep 3
"$py" tests/data/mavlink_peer.py autopilot --capture "$out/capture.mcap" \
  --to "udpout:127.0.0.1:$ap_port" --duration "$seconds" > "$out/autopilot.json"
# utime + stime of the service (fields 14 and 15 of /proc/PID/stat, in 1/100 s).
cpu() { awk '{ print ($14 + $15) / 100 }' "/proc/$(pgrep -P "$run" -f "$1" | head -n 1)/stat"; }
bridge_cpu=$(cpu heliwind-sensor-bridge)
downlink_cpu=$(cpu heliwind-downlink)
sleep 1
kill -TERM "$run"
wait "$run" || true

"$py" - "$out" "$seconds" "$bridge_cpu" "$downlink_cpu" <<'EOF'
import json, statistics, sys
out, seconds, bridge, downlink = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
autopilot = json.load(open(f"{out}/autopilot.json"))
start = autopilot["start_mono_ns"]
lat = sorted(
    (m["recv_mono_ns"] - (start + m["fields"]["time_usec"] * 1000)) * 1e-6
    for m in map(json.loads, open(f"{out}/gcs.jsonl"))
    if m["type"] == "WIND_COV"
)
q = lambda p: lat[int((len(lat) - 1) * p)]
print(f"{len(lat)} WIND_COV over {seconds:.0f} s of flight")
print(f"HIGHRES_IMU sent -> WIND_COV of its time received: p50 {q(0.5):.1f} ms, "
      f"p99 {q(0.99):.1f} ms, max {q(1.0):.1f} ms")
print(f"CPU: sensor-bridge {bridge:.1f} s ({100 * bridge / seconds:.1f} % of a core), "
      f"heliwind-downlink {downlink:.1f} s ({100 * downlink / seconds:.1f} % of a core)")
EOF
