#!/usr/bin/env bash
# Runs the Playwright tests against a freshly started workbench on a free
# loopback port with a throw-away database. Assumes scripts/build.sh --dev ran
# (SHOPKEEPER_PROFILE=release runs them on the release build of scripts/build.sh,
# as the README's item-switch benchmark does).
set -euo pipefail
cd "$(dirname "$0")/.."

target="${CARGO_TARGET_DIR:-target}"
profile="${SHOPKEEPER_PROFILE:-debug}"
bin="$target/$profile/shopkeeper"
[ -x "$bin" ] || { echo "e2e.sh: $bin is missing; run scripts/build.sh$([ "$profile" = debug ] && echo " --dev")" >&2; exit 1; }
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
tmp=$(mktemp -d)
# The live shop's models (issue 22): small ones trained for this run, about three minutes on
# two cores; seeded, so every run trains the same (SHOPKEEPER_SHOP_MODELS=DIR serves a fold
# folder of your own instead). Ten epochs do not yet answer a price question with the price;
# thirty at the quick learning rate do (the shop test asks one).
models="${SHOPKEEPER_SHOP_MODELS:-}"
if [ -z "$models" ]; then
  models="$tmp/models"
  echo "[e2e] training the live shop's models"
  "$bin" simulate --out "$tmp/sim" --interactions-per-db 100 >/dev/null
  # The authors' COREQA (`coreqa`) is left out: minutes per epoch even at this size (the
  # shop shows whichever systems the folder holds; tests/shop.rs covers any number).
  for system in proposed baseline coreqa-retrieve; do
    epochs=30; [ "$system" = coreqa-retrieve ] && epochs=10
    "$bin" train --data "$tmp/sim" --system "$system" --fold 0 --quick --epochs "$epochs" \
      --out "$models/$system" >"$tmp/train-$system.log" 2>&1 \
      || { cat "$tmp/train-$system.log" >&2; exit 1; }
  done
fi
# The serial tests sign the same evaluators in many times: a looser per-account throttle than
# the default 5 (the throttle itself is tested in tests/hardening.rs).
"$bin" serve --addr "127.0.0.1:$port" --database "sqlite://$tmp/e2e.db" --site-root "$target/site" \
  --sign-in-attempts 100 --models "$models" \
  >"$tmp/server.log" 2>&1 &
server=$!
cleanup() { kill "$server" 2>/dev/null || true; wait "$server" 2>/dev/null || true; rm -rf "$tmp"; }
trap cleanup EXIT

for _ in $(seq 1 100); do
  curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null 2>&1 && break
  kill -0 "$server" 2>/dev/null || { cat "$tmp/server.log" >&2; exit 1; }
  sleep 0.2
done

# TMPDIR: what the tests write for themselves (downloads, an import database) goes with $tmp.
TMPDIR="$tmp" SHOPKEEPER_BIN="$bin" BASE_URL="http://127.0.0.1:$port" npx --no-install playwright test -c end2end/playwright.config.ts "$@" \
  || { echo "--- server log ---" >&2; tail -n 50 "$tmp/server.log" >&2; exit 1; }
