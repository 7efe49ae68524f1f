#!/usr/bin/env bash
# Fuzzes the decoders that read other people's data (the MCAP capture reader, the JSON
# messages, the vehicle file, the TOML configuration) with the property tests of
# shared/tests/it/fuzz_decoders.rs: arbitrary bytes and mutations of the seeds in
# shared/tests/corpus/, no panic, bounded allocation, errors that name the file.
#
# CI runs the same tests with 256 cases per property as part of `cargo nextest run`; this
# script runs them longer: FUZZ_CASES per property (default 5000), release build.
#   scripts/fuzz.sh            # about a minute on two cores, after the build
#   FUZZ_CASES=100000 scripts/fuzz.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export FUZZ_CASES="${FUZZ_CASES:-5000}"
cargo test --release -p heliwind-shared --test it -- fuzz_decoders --test-threads 2
