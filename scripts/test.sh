#!/usr/bin/env bash
# The README's test command: the whole test suite on a fresh machine that has the Rust
# toolchain and python3. It installs cargo-nextest when absent (once, with `cargo install`); the
# tests that use Python readers make their own environment under target/pyenv on first use
# (tests/requirements.txt, pinned). Extra arguments go to `cargo nextest run`.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! cargo nextest --version >/dev/null 2>&1; then
  echo "test.sh: cargo-nextest is not installed; installing it (once, a few minutes)" >&2
  cargo install cargo-nextest --locked
fi
# One build for everything: the service binaries with the tests in the same invocation, so that
# cargo resolves the dependencies' features once (a separate `--bins` build would compile most
# of them twice); the whole-pipeline tests then find their binaries built.
cargo build --workspace --bins --tests
exec cargo nextest run --workspace "$@"
