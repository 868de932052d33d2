#!/usr/bin/env bash
# The Python package's tests: a virtual environment of its own (VENV, default
# target/python-venv) with python/requirements-test.txt, the package built and installed from
# python/ as a user installs it (pip, maturin), then pytest on python/tests.
#
#   scripts/python-test.sh [VENV] [pytest arguments...]
#
# HPR_BIN names an hpr binary for the tests to compare runs with (`hpr run --in-process`).
# Exit 77 (and a line starting SKIPPED) where it cannot run here: no python3 with venv, or the
# package registry cannot be reached. Any other failure is a failure.
set -uo pipefail
cd "$(dirname "$0")/.."
venv=${1:-target/python-venv}
shift || true

skip() {
    echo "SKIPPED the Python package's tests: $*"
    exit 77
}

command -v python3 >/dev/null 2>&1 || skip "python3 not found"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" >/dev/null 2>"$venv.err" || skip "python3 -m venv failed: $(tail -1 "$venv.err")"
    rm -f "$venv.err"
fi
venv=$(cd "$venv" && pwd)
py="$venv/bin/python"
# The build backend runs `maturin` from PATH: the environment's own.
export PATH="$venv/bin:$PATH"
if ! "$py" -m pip install -q --disable-pip-version-check -r python/requirements-test.txt >"$venv.pip.log" 2>&1; then
    skip "pip could not install python/requirements-test.txt (is the package registry reachable?): $(tail -1 "$venv.pip.log")"
fi
# The package as a user installs it; maturin comes from the requirements, so no download here.
# A build failure is the project's, not the machine's: it fails.
if ! "$py" -m pip install -q --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps ./python \
    >"$venv.build.log" 2>&1; then
    cat "$venv.build.log"
    echo "python-test: pip install ./python failed"
    exit 1
fi
rm -f "$venv.pip.log" "$venv.build.log"
# From the repository root, so that the installed package is imported, not python/hpr_sim.
exec "$py" -m pytest -q -p no:cacheprovider -W ignore::UserWarning python/tests "$@"
