#!/usr/bin/env bash
# Calibration benchmark (docs/estimator-v2.md): for each airframe (the truth helicopter,
# `heliwind sim --airframe-seed`), a calibration flight — a 360° heading sweep with the wind
# reference — is flown with flight seed 100 + airframe and `heliwind calibrate` writes the
# calibrated vehicle file; then every scenario of the same family is flown with flight seed
# 200 + airframe (other noise, turbulence and faults: a flight the calibration never saw) and
# replayed through the five processes with the vehicle file as flown and with the calibrated
# one; `heliwind report` scores both against truth.
# Families: the paper's truth (derivatives ±15 %) is calibrated on `heading-sweep`, the harsh
# truth (±25 %, lever arm, delays, biases) on `sweep-harsh`.
# Usage: scripts/bench-calibration.sh [OUT_DIR] [AIRFRAMES...]   (release build; ~12 min for two)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/bench-calibration}
shift || true
airframes=("${@:-11 12}")
read -r -a airframes <<< "${airframes[*]}"
mkdir -p "$out"
cargo build --release --bins --quiet
h=target/release/heliwind

score() { # log -> "speed kt / direction °" (or "/ —" in calm air)
  "$h" report "$1" --out "$1.report" 2>/dev/null | sed -n \
    -e 's/^error vs truth (60 s): speed RMS \([0-9.]*\) kt.*direction RMS \([0-9.]*\)°.*/\1 kt \/ \2°/p' \
    -e 's/^error vs truth (60 s): speed RMS \([0-9.]*\) kt.*direction not compared.*/\1 kt \/ —/p'
}

echo "| airframe | scenario (flight seed) | as flown | calibrated |"
echo "|---|---|---|---|"
for a in "${airframes[@]}"; do
  for family in heading-sweep sweep-harsh; do
    case $family in
      heading-sweep) scenarios="paper-closed paper-open calm strong gusty heading-sweep faults" ;;
      sweep-harsh) scenarios="harsh sweep-harsh" ;;
    esac
    d="$out/$a-$family"
    mkdir -p "$d"
    "$h" sim "$family" --seed $((100 + a)) --airframe-seed "$a" --out "$d/calibration.mcap" \
      --vehicle-out "$d/flown.toml" > /dev/null
    "$h" calibrate "$d/calibration.mcap" --vehicle "$d/flown.toml" --out "$d/calibrated.toml" \
      > "$d/calibration.txt"
    echo "| $a | calibration on $family (seed $((100 + a))): $(head -1 "$d/calibration.txt" | sed 's/.*: //') | | |"
    for s in $scenarios; do
      "$h" sim "$s" --seed $((200 + a)) --airframe-seed "$a" --out "$d/$s.mcap" > /dev/null
      row="| $a | $s ($((200 + a))) |"
      for v in flown calibrated; do
        "$h" replay "$d/$s.mcap" --vehicle "$d/$v.toml" --max --out "$d/$s-$v.log.mcap" > /dev/null 2>&1
        row="$row $(score "$d/$s-$v.log.mcap") |"
      done
      echo "$row"
    done
  done
done
