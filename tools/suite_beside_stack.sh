#!/usr/bin/env bash
# Run the test suite N times (default 5) with a real-time `parkact up` running beside it on the
# same machine (its own ROS domain; its plant busy-polls a core under SCHED_FIFO where
# permitted), as a shared CI machine would. Prints one line per run and a summary; the
# suite's output of each run is kept in runs/beside-<time>/run-K.log.
#   tools/suite_beside_stack.sh [N] [extra pytest args...]
set -uo pipefail
cd "$(dirname "$0")/.."
n="${1:-5}"
shift || true
bash tools/setup.sh >/dev/null || exit 1
out="runs/beside-$(date +%Y%m%d-%H%M%S)"
mkdir -p "$out"
ROS_DOMAIN_ID=0 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST setsid .venv/bin/parkact up --realtime >"$out/stack.log" 2>&1 &
stack=$!
trap 'kill -TERM -- -$stack 2>/dev/null; wait $stack 2>/dev/null' EXIT
sleep 10
passed=0
for k in $(seq 1 "$n"); do
    t0=$(date +%s)
    if .venv/bin/parkact-env python -m pytest tests -q -p no:cacheprovider -rs --timeout=600 "$@" >"$out/run-$k.log" 2>&1; then
        passed=$((passed + 1)); verdict=passed
    else
        verdict=FAILED
    fi
    echo "run $k: $verdict in $(( $(date +%s) - t0 )) s: $(tail -1 "$out/run-$k.log")"
    grep -E "^FAILED|^ERROR" "$out/run-$k.log" | sed 's/^/    /'
done
echo "suite beside a real-time stack: $passed of $n runs passed (logs in $out)"
[ "$passed" -eq "$n" ]
