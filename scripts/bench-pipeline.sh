#!/usr/bin/env bash
# Pipeline benchmark: replay throughput with --max on a 6-minute capture, and latency, CPU share
# and peak RSS of each service at 200 Hz real time. Prints the replay summaries; the README quotes
# them. Usage: scripts/bench-pipeline.sh [OUT_DIR]   (release build; takes about 3 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/bench-pipeline}
mkdir -p "$out"
cargo build --release --bins --quiet
bin=target/release
"$bin/heliwind" sim paper-closed --seed 1 --out "$out/paper-closed.mcap"
sed 's/^current_kg = .*/current_kg = 60.0/' vehicles/r50-hover.toml > "$out/r50-60kg.toml"

echo "== --max, 6 minutes of flight =="
"$bin/heliwind" replay "$out/paper-closed.mcap" --vehicle "$out/r50-60kg.toml" --max --out "$out/max.mcap"

echo "== real time (rate 1), first 2 minutes of flight =="
"$bin/heliwind" sim paper-closed --seed 1 --minutes 2 --out "$out/paper-closed-2min.mcap"
"$bin/heliwind" replay "$out/paper-closed-2min.mcap" --vehicle "$out/r50-60kg.toml" --rate 1 --out "$out/realtime.mcap"
