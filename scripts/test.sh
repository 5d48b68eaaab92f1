#!/usr/bin/env bash
# Install the project with its test dependencies (and Debian's Chromium and Caddy for the tests),
# then run lint, type checks and the whole test suite. The README's test command runs this file.
#
# It installs into the Python environment it is run in, at the versions constraints.txt pins
# (scripts/lock.sh writes it). With CALIBRATE_TEST_VENV=DIR (.ci/run sets it) it first creates
# a virtual environment in DIR, relative to the repository, and installs and tests in that.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -n "${CALIBRATE_TEST_VENV:-}" ]; then
  if ! python3 -m venv "$CALIBRATE_TEST_VENV"; then
    echo "scripts/test.sh: python3 -m venv failed (Debian's python3 needs python3-venv)" >&2
    exit 1
  fi
  # shellcheck disable=SC1091
  . "$CALIBRATE_TEST_VENV/bin/activate"
fi

# Debian's packages the tests run: Chromium (the browser tests) and Caddy (the TLS reverse
# proxy of the production guide, tests/server/test_reverse_proxy.py), installed when missing.
missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v caddy >/dev/null 2>&1 || missing+=(caddy)
if [ ${#missing[@]} -gt 0 ]; then
  sudo=()
  if [ "$(id -u)" != "0" ]; then sudo=(sudo); fi
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi

python3 -m pip install -q -c constraints.txt -e '.[test]'
# tests/test_dependencies.py then checks that the suite runs on the pinned versions.
export CALIBRATE_TEST_CONSTRAINED=1
# axe-core, the accessibility checker the browser tests inject (tests/e2e/a11y/package.json).
npm install --prefix tests/e2e/a11y --no-audit --no-fund --silent

# A real PostgreSQL server for the tests marked `both_databases` (Debian's `postgresql`,
# installed by scripts/postgres.sh when missing), unless one is given.
if [ -z "${CALIBRATE_TEST_POSTGRES_URL:-}" ]; then
  pg_dir=$(mktemp -d /tmp/calibrate-test-pg.XXXXXX)
  pg_port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  CALIBRATE_TEST_POSTGRES_URL=$(bash scripts/postgres.sh start "$pg_dir" "$pg_port")
  export CALIBRATE_TEST_POSTGRES_URL
  trap 'bash scripts/postgres.sh stop "$pg_dir" || true; rm -rf "$pg_dir"' EXIT
fi

python3 -m ruff check .
python3 -m mypy
# pytest exits 5 when it collected no test: that is a failure here, not a pass.
# Test files run in parallel, one worker more than there are cores (PYTEST_WORKERS overrides): much
# of the suite waits (Chromium plays motions in real time, bots and participants wait out watch
# times), and on 2 cores a third worker is faster (docs/benchmarks.md). A file's tests stay on
# one worker so its module fixtures are built once. pytest-benchmark, when some other package
# installed it, is off: it refuses to run beside xdist and this suite has no benchmark tests.
python3 -m pytest -n "${PYTEST_WORKERS:-$(($(nproc) + 1))}" --dist loadfile -p no:benchmark "$@"
