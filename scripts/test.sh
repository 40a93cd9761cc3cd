#!/usr/bin/env bash
# Set everything up from nothing (scripts/setup_env.sh), then run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
# shellcheck disable=SC1091
source scripts/env.sh
python -m pytest -q -p no:cacheprovider test "$@"
