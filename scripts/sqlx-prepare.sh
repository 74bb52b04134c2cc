#!/usr/bin/env bash
# Regenerates the committed `.sqlx/` query data that lets every build check
# its SQL at compile time without a database. Run after changing a query or
# a migration. Needs only python3 (for its sqlite3 module) and cargo.
set -euo pipefail
cd "$(dirname "$0")/.."

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
db="$tmp/prepare.db"
python3 - "$db" server/migrations <<'PY'
import pathlib, sqlite3, sys
db = sqlite3.connect(sys.argv[1])
# The table sqlx's migrator keeps, so queries may read it.
db.execute("""CREATE TABLE _sqlx_migrations (
    version BIGINT PRIMARY KEY, description TEXT NOT NULL,
    installed_on TIMESTAMP NOT NULL DEFAULT CURRENT_TIMESTAMP,
    success BOOLEAN NOT NULL, checksum BLOB NOT NULL, execution_time BIGINT NOT NULL)""")
for path in sorted(pathlib.Path(sys.argv[2]).glob("*.sql")):
    db.executescript(path.read_text())
    version, _, name = path.stem.partition("_")
    db.execute("INSERT INTO _sqlx_migrations VALUES (?, ?, CURRENT_TIMESTAMP, 1, x'00', 0)",
               (int(version), name.replace("_", " ")))
db.commit()
PY

rm -rf .sqlx
mkdir -p .sqlx
# Force the query macros to expand again, online, saving what they learn.
find app/src server/src -name '*.rs' -exec touch {} +
DATABASE_URL="sqlite://$db" SQLX_OFFLINE=false SQLX_OFFLINE_DIR="$PWD/.sqlx" \
  cargo check --quiet -p app --features ssr -p server --all-targets
echo "wrote $(ls .sqlx | wc -l) query files to .sqlx/"
