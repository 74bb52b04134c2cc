#!/usr/bin/env bash
# Regenerates the committed `.sqlx/` query data that lets every build check its SQL at compile
# time without a database, for both backends: each `sql!` query is described once against a
# SQLite database and once against a private PostgreSQL server (scripts/postgres.sh), both
# built from the migrations. Run after changing a query or a migration. Needs python3 (its
# sqlite3 module), PostgreSQL (installed by scripts/postgres.sh when missing) and cargo.
set -euo pipefail
cd "$(dirname "$0")/.."

tmp=$(mktemp -d)
trap 'scripts/postgres.sh stop "$tmp/pg" >/dev/null 2>&1 || true; rm -rf "$tmp"' EXIT
db="$tmp/prepare.db"
python3 - "$db" server/migrations/sqlite <<'PY'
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

pg_url=$(scripts/postgres.sh start "$tmp/pg")
psql -q -v ON_ERROR_STOP=1 "$pg_url" -c "CREATE TABLE _sqlx_migrations (
    version BIGINT PRIMARY KEY, description TEXT NOT NULL,
    installed_on TIMESTAMPTZ NOT NULL DEFAULT now(),
    success BOOLEAN NOT NULL, checksum BYTEA NOT NULL, execution_time BIGINT NOT NULL)"
for path in server/migrations/postgres/*.sql; do
    psql -q -v ON_ERROR_STOP=1 "$pg_url" -f "$path"
done

rm -rf .sqlx
mkdir -p .sqlx
# Force the query macros to expand again, online, saving what they learn: the SQLite half of
# every query against SQLite, then the PostgreSQL half against PostgreSQL.
for backend in sqlite postgres; do
    if [ "$backend" = sqlite ]; then url="sqlite://$db"; else url="$pg_url"; fi
    find app/src server/src server/benches -name '*.rs' -exec touch {} +
    DATABASE_URL="$url" SQLX_OFFLINE=false SQLX_OFFLINE_DIR="$PWD/.sqlx" \
      cargo check --quiet -p app -p server --all-targets \
        --features "app/ssr,app/prepare-$backend,server/prepare-$backend"
done
# And once as every build compiles: both halves, from the files just written.
find app/src server/src server/benches -name '*.rs' -exec touch {} +
SQLX_OFFLINE=true cargo check --quiet -p app --features ssr -p server --all-targets
echo "wrote $(ls .sqlx | wc -l) query files to .sqlx/"
