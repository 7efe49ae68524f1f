#!/usr/bin/env bash
# Pipeline benchmark: replay throughput with --max on a 6-minute and a 30-minute capture (the
# summary gives each service's and the supervisor's own CPU time and peak RSS, so the two show
# whether memory grows with the flight), `heliwind report` on both logs (peak RSS with GNU time
# when it is installed), and latency, CPU share and peak RSS of each service at 200 Hz real time.
# Prints the replay summaries; the README quotes them.
# Usage: scripts/bench-pipeline.sh [OUT_DIR]   (release build; takes about 6 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/bench-pipeline}
mkdir -p "$out"
cargo build --release --bins --quiet
bin=target/release
sed 's/^current_kg = .*/current_kg = 60.0/' vehicles/r50-hover.toml > "$out/r50-60kg.toml"

for minutes in 6 30; do
  "$bin/heliwind" sim paper-closed --seed 1 --minutes "$minutes" --out "$out/paper-closed-${minutes}min.mcap"
  echo "== --max, $minutes minutes of flight =="
  "$bin/heliwind" replay "$out/paper-closed-${minutes}min.mcap" --vehicle "$out/r50-60kg.toml" --max \
    --out "$out/max-${minutes}min.mcap"
  echo "== heliwind report on the $minutes-minute log =="
  report=("$bin/heliwind" report "$out/max-${minutes}min.mcap" --out "$out/report-${minutes}min")
  if [ -x /usr/bin/time ]; then
    /usr/bin/time -f "report: %e s wall, %U s user, peak RSS %M KiB" "${report[@]}" > /dev/null
  else
    time "${report[@]}" > /dev/null
  fi
done

echo "== real time (rate 1), first 2 minutes of flight =="
"$bin/heliwind" sim paper-closed --seed 1 --minutes 2 --out "$out/paper-closed-2min.mcap"
"$bin/heliwind" replay "$out/paper-closed-2min.mcap" --vehicle "$out/r50-60kg.toml" --rate 1 --out "$out/realtime.mcap"
