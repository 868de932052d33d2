#!/usr/bin/env bash
# Environment steps per second of hpr_sim and of POGEMA on comparable grids
# (python/bench/bench_env.py), each in its own virtual environment under target/: hpr_sim's is
# the tests' (scripts/python-test.sh makes it), POGEMA's gets pogema==1.4.0.
#
#   scripts/python-bench.sh [--robots 64,256] [--steps 100]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/python-test.sh target/python-venv -q -k parallel_api >/dev/null || {
    echo "python-bench: the hpr_sim environment could not be made (scripts/python-test.sh)"
    exit 1
}
if [ ! -x target/pogema-venv/bin/python ]; then
    python3 -m venv target/pogema-venv
fi
target/pogema-venv/bin/python -m pip install -q --disable-pip-version-check pogema==1.4.0
target/python-venv/bin/python python/bench/bench_env.py --sim hpr "$@"
target/pogema-venv/bin/python python/bench/bench_env.py --sim pogema "$@"
