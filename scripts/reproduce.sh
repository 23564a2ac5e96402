#!/usr/bin/env bash
# The long runs behind the design results: `aero train --car f1` with defaults for PPO,
# CMA-ES and random search (same tunnel budget), then `aero reproduce` (quick, or full with
# FULL=1). Outputs under ${OUT:-results/}.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-results}
cargo build --release
AERO=target/release/aero
for method in ppo cmaes random; do
    /usr/bin/env time -p "$AERO" train --car f1 --method "$method" --out "$OUT/f1_$method"
done
if [ "${FULL:-0}" = 1 ]; then
    /usr/bin/env time -p "$AERO" reproduce --out "$OUT/reproduce"
else
    /usr/bin/env time -p "$AERO" reproduce --quick --out "$OUT/reproduce_quick"
fi
