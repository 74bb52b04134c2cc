#!/usr/bin/env bash
# README command 2: every check the project has — formatting, clippy on every
# target and feature set that builds here, unit and integration tests, and
# the browser end-to-end tests. Installs what is missing first.
set -euo pipefail
cd "$(dirname "$0")/.."

# A cold build of every target and test here needs about 20 GB of disk; say so
# before compiling rather than fail half an hour in with "No space left on device".
need_gb=20
free_gb=$(df -Pk . | awk 'NR == 2 { print int($4 / 1048576) }')
if [ ! -d target ] && [ "$free_gb" -lt "$need_gb" ]; then
  echo "scripts/test.sh: only ${free_gb} GB free on $(df -P . | awk 'NR == 2 { print $6 }'); a cold build needs about ${need_gb} GB" >&2
fi

scripts/setup.sh --browser

step() { printf '\n==> %s\n' "$*"; }

step "cargo fmt --check"
cargo fmt --all --check

step "clippy: server side (ssr) and every crate's tests"
cargo clippy --workspace --all-targets -- -D warnings
step "clippy: browser side (hydrate, wasm32)"
cargo clippy -p app --lib --target wasm32-unknown-unknown --no-default-features --features hydrate -- -D warnings
if command -v nvcc >/dev/null 2>&1 && grep -q "^cuda *=" learn/Cargo.toml; then
  step "clippy: learn with the cuda feature (CUDA toolkit found)"
  cargo clippy -p learn --all-targets --features cuda -- -D warnings
fi

step "unit and integration tests"
cargo test --workspace

step "the store's tests on PostgreSQL (a private server, scripts/postgres.sh)"
pg_dir=$(mktemp -d)
trap 'scripts/postgres.sh stop "$pg_dir"; rm -rf "$pg_dir"' EXIT
pg_url=$(scripts/postgres.sh start "$pg_dir")
# The same suites as above, now on PostgreSQL: labeling, results, import, the store's own
# (schema equivalence, racing writers, two processes), and the routes and hardening checks.
SHOPKEEPER_TEST_POSTGRES="$pg_url" cargo test -p shopkeeper-tests --test integration -- \
  labeling results import store:: web:: routes hardening people
# Two `shopkeeper serve` processes on it, one killed with SIGKILL mid-labeling.
SHOPKEEPER_TEST_POSTGRES="$pg_url" cargo test -p server --test processes
scripts/postgres.sh stop "$pg_dir"
trap - EXIT
rm -rf "$pg_dir"

step "browser end-to-end tests"
scripts/build.sh --dev
scripts/e2e.sh
