#!/usr/bin/env bash
# A private PostgreSQL server for the tests and benchmarks: no system service, a cluster in a
# temporary folder on a free loopback port, run by an unprivileged account (PostgreSQL refuses
# to run as root; CI runs as root, so it runs as Debian's `postgres` account there).
#
#   scripts/postgres.sh start DIR   # installs postgresql if missing, prints the postgres:// URL
#   scripts/postgres.sh stop DIR
set -euo pipefail

cmd=${1:?usage: scripts/postgres.sh start|stop DIR}
dir=${2:?usage: scripts/postgres.sh start|stop DIR}

bin() {
    local found
    found=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1 || true)
    echo "$found"
}

as_owner() {
    if [ "$(id -u)" = 0 ]; then
        # `runuser` keeps the environment small; the cluster folder belongs to `postgres`.
        runuser -u postgres -- "$@"
    else
        "$@"
    fi
}

case "$cmd" in
start)
    if [ -z "$(bin)" ]; then
        echo "[postgres] installing Debian's postgresql" >&2
        sudo_cmd=""
        [ "$(id -u)" = 0 ] || sudo_cmd="sudo"
        $sudo_cmd apt-get update -qq >&2
        DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq postgresql >&2
    fi
    pg=$(bin)
    [ -n "$pg" ] || { echo "[postgres] no PostgreSQL binaries under /usr/lib/postgresql" >&2; exit 1; }
    mkdir -p "$dir"
    # The cluster's own folder: under $dir, or for root (whose folders `postgres` may not
    # enter) a fresh one in /tmp owned by `postgres`; $dir/cluster says which.
    if [ "$(id -u)" = 0 ]; then
        cluster=$(mktemp -d /tmp/shopkeeper-postgres.XXXXXX)
        chown postgres: "$cluster"
    else
        cluster="$dir/cluster.d"
        mkdir -p "$cluster"
    fi
    echo "$cluster" >"$dir/cluster"
    port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
    as_owner "$pg/initdb" -D "$cluster/data" -U shopkeeper --auth=trust -E UTF8 --locale=C.UTF-8 >"$dir/initdb.log" 2>&1 \
        || { cat "$dir/initdb.log" >&2; exit 1; }
    # Durability as a deployment would have it (fsync on): the kill -9 test relies on it.
    as_owner "$pg/pg_ctl" -D "$cluster/data" -l "$cluster/server.log" -w -t 60 \
        -o "-h 127.0.0.1 -p $port -k $cluster -c max_connections=300" start >&2 \
        || { cat "$cluster/server.log" >&2; exit 1; }
    as_owner "$pg/createdb" -h 127.0.0.1 -p "$port" -U shopkeeper shopkeeper >&2
    echo "$port" >"$dir/port"
    echo "postgres://shopkeeper@127.0.0.1:$port/shopkeeper"
    ;;
stop)
    pg=$(bin)
    cluster=$(cat "$dir/cluster" 2>/dev/null || true)
    if [ -n "$pg" ] && [ -n "$cluster" ] && [ -d "$cluster/data" ]; then
        as_owner "$pg/pg_ctl" -D "$cluster/data" -m fast -w stop >&2 || true
        rm -rf "$cluster"
    fi
    ;;
*)
    echo "usage: scripts/postgres.sh start|stop DIR" >&2
    exit 2
    ;;
esac
