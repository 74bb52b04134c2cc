#!/usr/bin/env bash
# Builds the workbench without cargo-leptos: the hydrate bundle (cargo for
# wasm32 + wasm-bindgen --target web + wasm-opt when available), the CSS,
# and the `shopkeeper` binary, into target/site and target/<profile>
# (under $CARGO_TARGET_DIR when that is set).
#   scripts/build.sh            release build (what README command 1 runs)
#   scripts/build.sh --dev      debug build (what the tests use)
set -euo pipefail
cd "$(dirname "$0")/.."

mode=release
case "${1:-}" in
  "" | --release) mode=release ;;
  --dev) mode=dev ;;
  *) echo "build.sh: unknown argument $1 (expected --release or --dev)" >&2; exit 2 ;;
esac

target="${CARGO_TARGET_DIR:-target}"
site="$target/site"
pkg="$site/pkg"
if [ "$mode" = release ]; then
  wasm_profile=wasm-release; wasm_dir=wasm-release; bin_flags=(--release)
else
  wasm_profile=dev; wasm_dir=debug; bin_flags=()
fi

echo "[build] browser bundle ($mode)"
cargo build --quiet -p app --lib --target wasm32-unknown-unknown \
  --no-default-features --features hydrate --profile "$wasm_profile"

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
wasm-bindgen --target web --no-typescript --out-dir "$tmp" --out-name shopkeeper \
  "$target/wasm32-unknown-unknown/$wasm_dir/app.wasm"
# Leptos (with LEPTOS_OUTPUT_NAME set at compile time) loads pkg/shopkeeper.wasm.
mv "$tmp/shopkeeper_bg.wasm" "$tmp/shopkeeper.wasm"

wasm_opt=node_modules/.bin/wasm-opt
if [ "$mode" = release ] && [ -x "$wasm_opt" ]; then
  echo "[build] wasm-opt -Oz"
  "$wasm_opt" -Oz --enable-bulk-memory --enable-nontrapping-float-to-int --enable-sign-ext \
    --enable-mutable-globals --enable-reference-types --enable-multivalue \
    -o "$tmp/shopkeeper.opt.wasm" "$tmp/shopkeeper.wasm"
  mv "$tmp/shopkeeper.opt.wasm" "$tmp/shopkeeper.wasm"
fi

cp style/main.css "$tmp/shopkeeper.css"

# Content-named assets (shopkeeper.<16 hex>.EXT) may be cached by browsers for a year; the
# names go to hash.txt, which `shopkeeper serve` hands to Leptos. Each is also stored
# gzip-compressed beside itself, which the server sends to browsers that accept it.
mkdir -p "$pkg"
rm -f "$pkg"/shopkeeper.*
hashes=""
for ext in js wasm css; do
  hash=$(sha256sum "$tmp/shopkeeper.$ext" | cut -c1-16)
  cp "$tmp/shopkeeper.$ext" "$pkg/shopkeeper.$hash.$ext"
  gzip -9 -k -n "$pkg/shopkeeper.$hash.$ext"
  hashes+="$ext: $hash"$'\n'
done
printf '%s' "$hashes" > "$site/hash.txt"
rm -f "$tmp"/*

echo "[build] shopkeeper binary ($mode)"
cargo build --quiet -p server --bin shopkeeper "${bin_flags[@]}"
wasm_file=$(ls "$pkg"/shopkeeper.*.wasm)
echo "[build] done: $pkg ($(du -h "$wasm_file" | cut -f1) wasm, $(du -h "$wasm_file.gz" | cut -f1) gzipped)"
