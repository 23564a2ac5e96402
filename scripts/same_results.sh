#!/usr/bin/env bash
# Check that a restructuring changed no result: run the same commands with two `aero` binaries
# and compare their outputs, ignoring only wall-clock fields (seconds, speeds).
#
#   scripts/same_results.sh OLD_AERO NEW_AERO [WORKDIR]
#
# OLD_AERO is typically the binary of the commit before the change (build it in a `git
# worktree`), NEW_AERO `target/release/aero`. Exit status 0 when every output matches. Takes
# about 80 s on 2 idle cores.
set -euo pipefail

if [ $# -lt 2 ]; then
    echo "usage: $0 OLD_AERO NEW_AERO [WORKDIR]" >&2
    exit 2
fi
old=$(realpath "$1")
new=$(realpath "$2")
work=${3:-$(mktemp -d)}
mkdir -p "$work"

# Fields that measure the machine, not the result.
strip() {
    python3 -c '
import json, sys
SPEED = {"seconds", "particles_per_second", "cells_per_second", "wall_seconds", "elapsed"}
def clean(v):
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items() if k not in SPEED}
    if isinstance(v, list):
        return [clean(x) for x in v]
    return v
print(json.dumps(clean(json.load(open(sys.argv[1]))), sort_keys=True, indent=1))
' "$1"
}

run_both() {
    local name=$1
    shift
    for which in old new; do
        local bin=$old
        [ "$which" = new ] && bin=$new
        local dir="$work/$which/$name"
        rm -rf "$dir"
        mkdir -p "$dir"
        # shellcheck disable=SC2145
        (cd "$dir" && "$bin" "${@//@OUT@/$dir/out}" >stdout.txt 2>stderr.txt) || {
            echo "FAIL $name ($which exited non-zero; $dir/stderr.txt)"
            return 1
        }
    done
}

fail=0
compare_json() {
    local name=$1 file=$2
    if diff <(strip "$work/old/$name/$file") <(strip "$work/new/$name/$file") >/dev/null; then
        echo "same $name: $file"
    else
        echo "DIFFERENT $name: $file"
        fail=1
    fi
}
compare_file() {
    local name=$1 file=$2
    if cmp -s "$work/old/$name/$file" "$work/new/$name/$file"; then
        echo "same $name: $file"
    else
        echo "DIFFERENT $name: $file"
        fail=1
    fi
}

run_both eval-particles evaluate --car f1 --json
compare_json eval-particles stdout.txt
run_both eval-lattice evaluate --car f1 --nx 32 --solver lattice --json
compare_json eval-lattice stdout.txt
run_both eval-trt evaluate --car f1 --nx 32 --solver lattice --collision trt \
    --lattice-reynolds 1000 --json
compare_json eval-trt stdout.txt
for method in ppo cmaes random; do
    run_both "train-$method" train --car f1 --nx 32 --steps 4096 --no-lattice-check \
        --method "$method" --out @OUT@
    compare_file "train-$method" out/curves.csv
    compare_json "train-$method" out/report.json
done
run_both train-lattice train --car f1 --solver lattice --evaluations 30 --out @OUT@
compare_file train-lattice out/curves.csv
compare_json train-lattice out/report.json
run_both rl-check rl-check --env cartpole --steps 20000 --seed 1
# Its one line ends with the wall time and the speed.
for which in old new; do
    sed -E 's/, [0-9.]+ s \([0-9]+ steps\/s\)$//' "$work/$which/rl-check/stdout.txt" \
        >"$work/$which/rl-check/result.txt"
done
compare_file rl-check result.txt

if [ $fail -ne 0 ]; then
    echo "some results differ; outputs in $work" >&2
    exit 1
fi
echo "every result is the same ($work)"
