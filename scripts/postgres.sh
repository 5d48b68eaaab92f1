#!/usr/bin/env bash
# Start (or stop) a throw-away PostgreSQL server in DIR, listening on 127.0.0.1:PORT only.
#
#   scripts/postgres.sh start DIR [PORT]   # prints the server's SQLAlchemy URL (database "calibrate")
#   scripts/postgres.sh stop DIR
#
# Uses Debian's `postgresql` package (installed when missing and run as root). As root the server
# runs as the `postgres` user, as PostgreSQL requires. Authentication is `trust` on the loopback
# interface only: this is for tests and benchmarks, never for a study's data.
set -euo pipefail

cmd=${1:?usage: postgres.sh start|stop DIR [PORT]}
dir=$(realpath -m "${2:?usage: postgres.sh start|stop DIR [PORT]}")
port=${3:-55432}

if ! ls -d /usr/lib/postgresql/*/bin >/dev/null 2>&1; then
  if [ "$(id -u)" = "0" ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null
  else
    sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null
  fi
fi
bin=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -n 1)

as_owner() {
  if [ "$(id -u)" = "0" ]; then runuser -u postgres -- "$@"; else "$@"; fi
}

case "$cmd" in
  start)
    mkdir -p "$dir"
    if [ "$(id -u)" = "0" ]; then chown postgres: "$dir"; fi
    if [ ! -f "$dir/data/PG_VERSION" ]; then
      as_owner "$bin/initdb" -D "$dir/data" -U calibrate -A trust -E UTF8 --no-instructions >/dev/null
    fi
    as_owner "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 \
      -o "-p $port -k $dir -c listen_addresses=127.0.0.1 -c max_connections=200" start >/dev/null
    if ! as_owner "$bin/psql" -h 127.0.0.1 -p "$port" -U calibrate -d postgres -tAc \
        "SELECT 1 FROM pg_database WHERE datname = 'calibrate'" | grep -q 1; then
      as_owner "$bin/createdb" -h 127.0.0.1 -p "$port" -U calibrate calibrate
    fi
    echo "postgresql+psycopg://calibrate@127.0.0.1:$port/calibrate"
    ;;
  stop)
    as_owner "$bin/pg_ctl" -D "$dir/data" -m fast -w stop >/dev/null
    ;;
  *)
    echo "usage: postgres.sh start|stop DIR [PORT]" >&2
    exit 2
    ;;
esac
