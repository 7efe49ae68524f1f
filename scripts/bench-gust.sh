#!/usr/bin/env bash
# Gust-model benchmark (docs/gust-model.md): identify on one flight, measure on others of the
# same helicopter. For each airframe (the truth helicopter, `heliwind sim --airframe-seed`: its
# derivative errors, with the paper's gust model as its gust response) an open-loop flight
# `gust-open` with flight seed 100 + airframe is flown and `heliwind identify` writes the vehicle
# file with the `[gust]` table; then `gust-closed` is flown with flight seeds 201, 202, ...
# (other noise and turbulence: flights the identification never saw) and replayed through the
# five processes three ways: the identified `[gust]` table with configs/gust.toml; the vehicle
# file as flown with configs/accel-bias.toml (the same tuning without the gust model); and the
# vehicle file as flown with the shipped configuration. `heliwind report` scores each against
# truth: the 60 s sustained-wind error, the lateral (body y) tracking bandwidth, NIS/dof.
# With CALIBRATE=1 the vehicle file as flown is first calibrated on a heading sweep of the same
# airframe (`heading-sweep`, seed 100 + airframe, `heliwind calibrate`) and the calibrated file
# takes its place everywhere (identification and the three replays).
# Usage: [CALIBRATE=1] scripts/bench-gust.sh [OUT_DIR] [AIRFRAME] [FLIGHTS]
#        (release build; ~1.5 min an airframe and three flights)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/bench-gust}
airframe=${2:-5}
flights=${3:-3}
mkdir -p "$out"
cargo build --release --bins --quiet
h=target/release/heliwind

pipeline() { # estimator config -> the same as a pipeline configuration ([estimator.*] tables)
  sed 's/^\[/[estimator./' "services/estimator/configs/$1" > "$out/pipeline-$1"
}
pipeline gust.toml
pipeline accel-bias.toml

score() { # log -> "speed kt / direction ° · body y rad/s · NIS/dof"
  local r="$1.report"
  "$h" report "$1" --out "$r" > "$r.txt" 2>/dev/null
  local error bw nis
  error=$(sed -n 's/^error vs truth (60 s): speed RMS \([0-9.]*\) kt.*direction RMS \([0-9.]*\)°.*/\1 kt \/ \2°/p' "$r.txt")
  bw=$(python3 -c "import json,sys; a=[x for x in json.load(open(sys.argv[1])) if x['frame']=='body'][0]['axes'][1]['bandwidth_radps']; print('%.1f' % a if a else '—')" "$r/spectra.json")
  nis=$(python3 -c "import json,sys; print('%.2f' % json.load(open(sys.argv[1]))['filter']['nis_per_dof'])" "$r/summary.json")
  echo "$error · $bw rad/s · $nis"
}

d="$out/$airframe"
mkdir -p "$d"
"$h" sim gust-open --seed $((100 + airframe)) --airframe-seed "$airframe" \
  --out "$d/identification.mcap" --vehicle-out "$d/flown.toml" > /dev/null
if [ "${CALIBRATE:-0}" = 1 ]; then
  "$h" sim heading-sweep --seed $((100 + airframe)) --airframe-seed "$airframe" \
    --out "$d/sweep.mcap" > /dev/null
  "$h" calibrate "$d/sweep.mcap" --vehicle "$d/flown.toml" --out "$d/calibrated.toml" \
    > "$d/calibration.txt" 2>&1
  echo "airframe $airframe, calibrated on heading-sweep seed $((100 + airframe)): $(sed -n 's/^gains of .*: //p' "$d/calibration.txt")"
  cp "$d/calibrated.toml" "$d/flown.toml"
fi
"$h" identify "$d/identification.mcap" --vehicle "$d/flown.toml" --out "$d/flown-gust.toml" \
  > "$d/identify.txt"
echo "airframe $airframe, identified on gust-open seed $((100 + airframe)): $(grep -c ' yes$' "$d/identify.txt") parameters identified, average cost $(sed -n 's/^average *//p' "$d/identify.txt") ($d/identify.txt)"
echo
echo "| gust-closed flight seed | identified [gust], configs/gust.toml | no [gust], configs/accel-bias.toml | no [gust], shipped |"
echo "|---|---|---|---|"
for k in $(seq 1 "$flights"); do
  s=$((200 + k))
  "$h" sim gust-closed --seed "$s" --airframe-seed "$airframe" --out "$d/closed-$s.mcap" > /dev/null
  "$h" replay "$d/closed-$s.mcap" --vehicle "$d/flown-gust.toml" --config "$out/pipeline-gust.toml" \
    --max --out "$d/$s-gust.log.mcap" > /dev/null 2>&1
  "$h" replay "$d/closed-$s.mcap" --vehicle "$d/flown.toml" --config "$out/pipeline-accel-bias.toml" \
    --max --out "$d/$s-accel-bias.log.mcap" > /dev/null 2>&1
  "$h" replay "$d/closed-$s.mcap" --vehicle "$d/flown.toml" --max --out "$d/$s-shipped.log.mcap" \
    > /dev/null 2>&1
  echo "| $s | $(score "$d/$s-gust.log.mcap") | $(score "$d/$s-accel-bias.log.mcap") | $(score "$d/$s-shipped.log.mcap") |"
done
