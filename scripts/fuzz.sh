#!/usr/bin/env bash
# Fuzz every loader with cargo-fuzz (nightly): PNG height maps and masks, OBJ, STL,
# safetensors policies, trainer checkpoints, ONNX models and TOML configs. Each target runs
# from its committed corpus (fuzz/corpus/TARGET, which grows) with allocations capped at
# 512 MB; a crash, an abort, a leak or a larger allocation fails the script.
#
#   scripts/fuzz.sh SECONDS            each target for SECONDS (CI: 20)
#   RUNS=1000000 scripts/fuzz.sh       each target for RUNS executions (BENCHMARKS.md)
#
# The last line of each target's log ("Done N runs in S second(s)") is printed.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
SECONDS_PER_TARGET=${1:-30}
TARGETS=(png_heightmap png_mask obj_mesh stl_mesh safetensors_policy checkpoint onnx_model toml_config)
cargo +nightly fuzz build -O >/dev/null
if [ -n "${RUNS:-}" ]; then limit=(-runs="$RUNS"); else limit=(-max_total_time="$SECONDS_PER_TARGET"); fi
mkdir -p artifacts logs
for target in "${TARGETS[@]}"; do
    mkdir -p "corpus/$target"
    if ! cargo +nightly fuzz run -O "$target" "corpus/$target" -- \
        "${limit[@]}" -rss_limit_mb=512 -malloc_limit_mb=512 -max_len=262144 \
        -print_final_stats=1 >"logs/$target.log" 2>&1; then
        tail -n 40 "logs/$target.log"
        echo "fuzz: $target failed (log: fuzz/logs/$target.log, input under fuzz/artifacts/)" >&2
        exit 1
    fi
    printf '%-20s %s\n' "$target" "$(grep -E '^Done [0-9]+ runs' "logs/$target.log" | tail -n 1)"
done
