#!/usr/bin/env bash
# The whole test suite on a fresh machine: set-up (idempotent), then pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# One pytest worker per core (pytest-xdist): the suite is CPU-bound and single-threaded per test.
exec .venv/bin/python -m pytest -q -n auto "$@"
