#!/usr/bin/env bash
# Peak resident memory of free-solver evaluations of the f1 preset (nx = 256) at growing
# particle counts: the free solver stores no particles, so the peak must not grow with N.
# Usage: scripts/tunnel_memory.sh   (builds the release binary first)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
for exp in 16 20 24; do
    n=$((1 << exp))
    rss=$( { /usr/bin/time -v target/release/aero evaluate --car f1 --particles "$n" --bursts 1 --json >/dev/null; } 2>&1 |
        awk -F: '/Maximum resident set size/ { gsub(/ /, "", $2); print $2 }')
    printf 'particles 2^%d = %9d   peak RSS %6.1f MiB\n' "$exp" "$n" "$(echo "$rss / 1024" | bc -l)"
done
