#!/usr/bin/env bash
# Run the test suite N times (default 5) with a real-time `parkact up` running beside it on the
# same machine (its own ROS domain; its plant busy-polls a core under SCHED_FIFO where
# permitted), as a shared CI machine would. Prints one line per run and a summary; the
# suite's output of each run is kept in runs/beside-<time>/run-K.log, each failure's report in
# run-K.failures as it happens.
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
suite=
# a stop signal to this script stops the suite running now and the stack: each runs in a
# session of its own (a suite's pytest does not name this clone on its command line, so
# pkill -f finds the script alone, and a suite left running loads the next one)
stop_all() {
    for g in $suite $stack; do kill -TERM -- -"$g" 2>/dev/null; done
    sleep 2
    for g in $suite $stack; do kill -KILL -- -"$g" 2>/dev/null; done
    wait 2>/dev/null
}
trap stop_all EXIT
trap 'exit 143' TERM
trap 'exit 129' HUP
trap 'exit 130' INT
sleep 10
passed=0
for k in $(seq 1 "$n"); do
    t0=$(date +%s)
    PARKACT_FAILURE_LOG="$PWD/$out/run-$k.failures" setsid .venv/bin/parkact-env python -m pytest tests -q -p no:cacheprovider -rs --timeout=600 "$@" >"$out/run-$k.log" 2>&1 &
    suite=$!
    if wait "$suite"; then
        passed=$((passed + 1)); verdict=passed
    else
        verdict=FAILED
    fi
    suite=
    echo "run $k: $verdict in $(( $(date +%s) - t0 )) s: $(tail -1 "$out/run-$k.log")"
    grep -E "^FAILED|^ERROR" "$out/run-$k.log" | sed 's/^/    /'
done
echo "suite beside a real-time stack: $passed of $n runs passed (logs in $out)"
[ "$passed" -eq "$n" ]
