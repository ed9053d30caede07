#!/usr/bin/env bash
# Set everything up (idempotent), then run the test suite with its own ROS domain.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
exec .venv/bin/parkact-env python -m pytest tests -q -p no:cacheprovider -rs --timeout=600 --durations=15 "$@"
