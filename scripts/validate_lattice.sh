#!/usr/bin/env bash
# The lattice solver's validation table (BENCHMARKS.md): every `aero validate` case at the
# resolution the table quotes, printed as Markdown.
#   scripts/validate_lattice.sh [threads] [collision]    (collision: regularised or trt)
set -euo pipefail
cd "$(dirname "$0")/.."
threads=${1:-2}
collision=${2:-regularised}
cargo build --release --quiet
aero=target/release/aero
cases=(
    "--case poiseuille --cells 16"
    "--case shear-wave --cells 64"
    "--case sphere --re 10 --radius 4"
    "--case sphere --re 100 --radius 4"
    "--case sphere --re 100 --radius 8"
    "--case cylinder --cells 6"
    "--case cylinder --cells 10"
)
echo "| case | parameters | quantity | computed | reference | relative error | cells | steps | seconds |"
echo "|---|---|---|---|---|---|---|---|---|"
for c in "${cases[@]}"; do
    # shellcheck disable=SC2086
    $aero validate $c --threads "$threads" --collision "$collision" --json | python3 -c '
import json, sys
v = json.load(sys.stdin)
print("| %s | %s | %s | %.5g | %.5g | %.2f %% | %d | %d | %.1f |" % (
    v["case"], v["parameters"], v["quantity"], v["computed"], v["reference"],
    100 * v["relative_error"], v["cells"], v["steps"], v["seconds"]))
'
done
