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

# The first study: the quick reproduction (simulate, preprocess, train all three systems on two
# folds, predict, judge; about ten minutes the first time, resumed or skipped afterwards), its
# human-evaluation subset imported with the judge's verdicts.
"$bin" reproduce --data data/sim --out data/reproduce --quick
import_once() {
  local name=$1; shift
  if out=$("$bin" import --study "$name" "$@" 2>&1); then
    echo "[run] $out"
  elif grep -q "already exists" <<<"$out"; then
    echo "[run] study \"$name\" already imported"
  else
    echo "$out" >&2; exit 1
  fi
}
import_once "quick reproduction (human subset)" --predictions data/reproduce/study.json

# The paper authors' 458 evaluated turns, when their data sits beside the repository.
original=../shared/original
if [ -f "$original/predictions-458.csv" ]; then
  import_once "paper-458 (Doering et al. 2021)" --judge \
    --predictions "$original/predictions-458.csv" --databases "$original/databases"
fi

addr="${SHOPKEEPER_ADDR:-127.0.0.1:3000}"
echo "[run] starting the workbench at http://$addr"
exec "$bin" serve --addr "$addr" --site-root "$target/site" "$@"
