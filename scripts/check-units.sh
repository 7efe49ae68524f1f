#!/usr/bin/env bash
# Scores every heliwind unit, as deploy/install.sh lays it out (with its drop-ins), with
# `systemd-analyze security` and fails when one is exposed above 2.0 (on its 0–10 scale).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v systemd-analyze >/dev/null; then
  echo "check-units.sh: systemd-analyze is needed (Debian: systemd)" >&2
  exit 1
fi
root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
deploy/install.sh --destdir "$root" --units-only >/dev/null
status=0
for unit in deploy/systemd/heliwind-*.service; do
  name=$(basename "$unit")
  # The threshold is on systemd's internal 0–100 scale: 20 is an exposure of 2.0.
  if ! out=$(systemd-analyze security --offline=true --root="$root" --threshold=20 "$name" 2>&1); then
    status=1
  fi
  echo "$out" | tail -n 1
done
exit $status
