#!/usr/bin/env bash
# heliwind's UKF engine against filterpy's, side by side in one run: filterpy 1.4.5's
# UnscentedKalmanFilter (stock: one Python call per sigma point, per-point residuals) and the
# criterion bench `ukf_engine`, both one predict + update at n = 16, m = 13 with the same trivial
# model and configuration (scripts/bench/filterpy_step.py says which). Prints both medians and
# the ratio. filterpy, numpy and scipy go into a project-local environment (target/bench-filterpy-env).
# Usage: scripts/bench-filterpy.sh
set -euo pipefail
cd "$(dirname "$0")/.."
env=target/bench-filterpy-env
requirements="filterpy==1.4.5 numpy==2.4.6 scipy==1.17.1"
if [ "$(cat "$env/requirements" 2>/dev/null)" != "$requirements" ]; then
  rm -rf "$env"
  python3 -m venv "$env"
  # shellcheck disable=SC2086
  "$env/bin/pip" install --quiet $requirements
  echo "$requirements" > "$env/requirements"
fi
filterpy_us=$("$env/bin/python" scripts/bench/filterpy_step.py 2000 7 | awk '/^filterpy_step_us/ {print $2}')
bench=$(cargo bench --quiet -p heliwind-estimator --bench ukf_engine -- --exact ukf_engine \
  --warm-up-time 2 --measurement-time 5 2>&1)
# criterion: "ukf_engine  time:   [low median high]" with a unit per value.
read -r value unit < <(echo "$bench" | awk '/time:/ {print $5, $6; exit}')
case "$unit" in
  ns) heliwind_us=$(awk -v v="$value" 'BEGIN {print v / 1000}') ;;
  µs|us) heliwind_us=$value ;;
  ms) heliwind_us=$(awk -v v="$value" 'BEGIN {print v * 1000}') ;;
  *) echo "cannot read the criterion median from: $bench" >&2; exit 1 ;;
esac
echo "filterpy 1.4.5 (stock), one predict + update: ${filterpy_us} µs (median of 7 × 2000 steps)"
echo "heliwind ukf_engine (criterion median):        ${heliwind_us} µs"
awk -v f="$filterpy_us" -v h="$heliwind_us" 'BEGIN {printf "ratio: heliwind is %.0f× faster\n", f / h}'
