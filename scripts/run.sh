#!/usr/bin/env bash
# README command 1: installs what is missing, builds the release workbench
# and starts it at http://127.0.0.1:3000 (Ctrl-C stops it). DATABASE_URL
# chooses another database; extra arguments go to `shopkeeper serve`.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh
scripts/build.sh --release

target="${CARGO_TARGET_DIR:-target}"
bin="$target/release/shopkeeper"

# A first study with real content: the paper authors' 458 evaluated turns,
# when their data sits beside the repository (../shared/original).
original=../shared/original
if [ -f "$original/predictions-458.csv" ]; then
  if out=$("$bin" import --study "paper-458 (Doering et al. 2021)" \
      --predictions "$original/predictions-458.csv" --databases "$original/databases" 2>&1); then
    echo "[run] $out"
  elif grep -q "already exists" <<<"$out"; then
    echo "[run] study paper-458 already imported"
  else
    echo "$out" >&2; exit 1
  fi
fi

addr="${SHOPKEEPER_ADDR:-127.0.0.1:3000}"
echo "[run] starting the workbench at http://$addr"
exec "$bin" serve --addr "$addr" --site-root "$target/site" "$@"
