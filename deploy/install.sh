#!/usr/bin/env bash
# Installs heliwind on a systemd machine: the binaries, the units with their sandbox drop-ins,
# the system user (sysusers.d), the iceoryx2 root on /run (tmpfiles.d), and the configuration
# in /etc/heliwind (an existing file there is kept: it is the operator's).
#
#   deploy/install.sh [--destdir DIR] [--units-only]
#
# --destdir DIR  install below DIR (packaging, or a check); nothing is started or reloaded.
# --units-only   leave out the binaries (scripts/check-units.sh scores the units this way).
# Without --destdir, as root: also creates the user and /run/heliwind and reloads systemd;
# then `systemctl enable --now heliwind.target` starts the set.
set -euo pipefail
cd "$(dirname "$0")/.."

destdir=""
units_only=false
while [ $# -gt 0 ]; do
  case "$1" in
    --destdir) destdir=${2:?--destdir needs a folder}; shift 2 ;;
    --units-only) units_only=true; shift ;;
    *) echo "install.sh: unknown argument $1 (see the comment at the top)" >&2; exit 2 ;;
  esac
done

# The binaries; heliwind-foxglove (the live view, `heliwind run --live`) has no unit.
services=(sensor-bridge notch-filter estimator wind-stats logger downlink foxglove)
bin="$destdir/usr/bin"
units="$destdir/usr/lib/systemd/system"
etc="$destdir/etc/heliwind"

if ! $units_only; then
  for b in heliwind "${services[@]/#/heliwind-}"; do
    if [ ! -x "target/release/$b" ]; then
      echo "install.sh: target/release/$b is missing: run \`cargo build --release --bins\` first" >&2
      exit 2
    fi
  done
  install -d -m 0755 "$bin"
  install -m 0755 target/release/heliwind "${services[@]/#/target/release/heliwind-}" "$bin/"
fi

install -d -m 0755 "$units" "$units/heliwind-.service.d" "$units/heliwind-estimator.service.d" \
  "$units/heliwind-downlink.service.d"
install -m 0644 deploy/systemd/*.service deploy/systemd/heliwind.target "$units/"
install -m 0644 deploy/systemd/heliwind-.service.d/*.conf "$units/heliwind-.service.d/"
install -m 0644 deploy/systemd/heliwind-estimator.service.d/*.conf "$units/heliwind-estimator.service.d/"
install -m 0644 deploy/systemd/heliwind-downlink.service.d/*.conf "$units/heliwind-downlink.service.d/"
install -D -m 0644 deploy/sysusers.d/heliwind.conf "$destdir/usr/lib/sysusers.d/heliwind.conf"
install -D -m 0644 deploy/tmpfiles.d/heliwind.conf "$destdir/usr/lib/tmpfiles.d/heliwind.conf"
install -D -m 0644 README.md "$destdir/usr/share/doc/heliwind/README.md"

install -d -m 0755 "$etc"
keep_or_install() { # SOURCE NAME
  if [ -e "$etc/$2" ]; then
    echo "install.sh: keeping the existing $etc/$2"
  else
    install -m 0644 "$1" "$etc/$2"
  fi
}
keep_or_install deploy/iceoryx2.toml iceoryx2.toml
keep_or_install services/estimator/estimator.toml estimator.toml
keep_or_install services/notch-filter/notch.toml notch-filter.toml
keep_or_install services/wind-stats/wind-stats.toml wind-stats.toml

if [ -z "$destdir" ] && [ "$(id -u)" -eq 0 ] && command -v systemctl >/dev/null; then
  systemd-sysusers heliwind.conf
  systemd-tmpfiles --create heliwind.conf
  systemctl daemon-reload
  echo "install.sh: installed; start with: systemctl enable --now heliwind.target"
fi
