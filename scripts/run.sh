#!/usr/bin/env bash
# README command 1: installs what is missing, builds the release workbench
# and starts it at http://127.0.0.1:3000 (Ctrl-C stops it).
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh
scripts/build.sh --release

addr="${SHOPKEEPER_ADDR:-127.0.0.1:3000}"
echo "[run] starting the workbench at http://$addr"
target="${CARGO_TARGET_DIR:-target}"
exec "$target/release/shopkeeper" serve --addr "$addr" --site-root "$target/site" "$@"
