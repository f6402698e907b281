#!/usr/bin/env bash
# Instructions per call of the firmware core's hot paths, counted by valgrind's callgrind
# (instruction counts are exact and reproducible; no timing). Usage:
#   bench/firmware/callgrind.sh [BUILD_DIR]      (default: build)
# Each figure = instructions collected inside the function (inclusive of its callees, via
# --toggle-collect) divided by its number of calls in the driver's workload.
set -euo pipefail
BUILD=${1:-build}
DRV="$BUILD/bench/firmware/callgrind_driver"
[ -x "$DRV" ] || { echo "missing $DRV (build the 'callgrind_driver' target)" >&2; exit 1; }
command -v valgrind >/dev/null || { echo "valgrind not installed" >&2; exit 1; }
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

# count FUNC MODE...: prints "instructions calls"
count() {
    local func=$1; shift
    local out="$TMP/cg.out"
    local calls
    calls=$(valgrind --tool=callgrind --callgrind-out-file="$out" --toggle-collect="$func" "$DRV" "$@" 2>/dev/null \
            | awk '/^calls/ {print $2}')
    local ir
    ir=$(awk '/^summary:/ {print $2}' "$out")
    echo "$ir $calls"
}

per_call() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", a / b }'; }

echo "remnant firmware core: instructions per call (valgrind --tool=callgrind, RM_MODEL_LEVELS=64, gcc $(gcc -dumpversion), $(grep -m1 CMAKE_BUILD_TYPE:STRING "$BUILD/CMakeCache.txt" | cut -d= -f2) build)"
echo
echo "| operation                                         | instructions | calls  | per call | goal  |"
echo "|---------------------------------------------------|--------------|--------|----------|-------|"
read -r ir calls < <(count rm_model_apply segment)
printf "| %-49s | %12s | %6s | %8s | %5s |\n" "segment update (rm_model_apply, per channel)" "$ir" "$calls" "$(per_call "$ir" "$calls")" "500"
names=("baseline" "Newton (model slope)" "paper secant" "safe secant (default)")
for law in 0 1 2 3; do
    read -r ir calls < <(count rm_law_update law $law)
    printf "| %-49s | %12s | %6s | %8s | %5s |\n" "law step rm_law_update: ${names[$law]}" "$ir" "$calls" "$(per_call "$ir" "$calls")" "300"
done
read -r ir calls < <(count rm_law_begin law 3)
printf "| %-49s | %12s | %6s | %8s | %5s |\n" "safe secant seed rm_law_begin (rho^-1, START)" "$ir" "$((calls > 0 ? 400 : 0))" "$(per_call "$ir" 400)" "-"
out="$TMP/tick.out"
line=$(valgrind --tool=callgrind --callgrind-out-file="$out" --toggle-collect=rm_core_tick "$DRV" tick 2>/dev/null | awk '/^calls/')
ticks=$(echo "$line" | awk '{print $2}'); segs=$(echo "$line" | awk '{print $4}')
ir=$(awk '/^summary:/ {print $2}' "$out")
printf "| %-49s | %12s | %6s | %8s | %5s |\n" "rm_core_tick, 256 ch / 16 amps, per segment out" "$ir" "$segs" "$(per_call "$ir" "$segs")" "-"
printf "| %-49s | %12s | %6s | %8s | %5s |\n" "rm_core_tick, per tick (256 channels)" "$ir" "$ticks" "$(per_call "$ir" "$ticks")" "-"

# count_node MODE...: "instructions calls" of everything the port calls on the node (receive + transmit)
count_node() {
    local out="$TMP/node.out"
    local calls
    calls=$(valgrind --tool=callgrind --callgrind-out-file="$out" --toggle-collect=rm_can_poll_tx \
            --toggle-collect=rm_can_handle_frame "$DRV" "$@" 2>/dev/null | awk '/^calls/ {print $2}')
    echo "$(awk '/^summary:/ {print $2}' "$out") $calls"
}
echo
echo "node behind the CAN glue (rm_can_poll_tx + rm_can_handle_frame), simulated CAN FD bus, model plant;"
echo "per channel per iteration = instructions / measurements answered; idle = per 1 ms poll round, every channel IDLE"
echo
echo "| channels | amplifiers = channels | amplifiers = 8 | idle 1 ms tick |"
echo "|----------|-----------------------|----------------|----------------|"
for n in 64 256 1024; do
    read -r ir1 c1 < <(count_node node "$n" 0)
    read -r ir2 c2 < <(count_node node "$n" 8)
    read -r ir3 c3 < <(count_node idle "$n")
    printf "| %8s | %21s | %14s | %14s |\n" "$n" "$(per_call "$ir1" "$c1")" "$(per_call "$ir2" "$c2")" "$(per_call "$ir3" "$c3")"
done
echo "(goals: <= 1500 per channel per iteration, 1024/64 <= 1.2; idle <= 500)"
