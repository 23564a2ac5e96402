#!/usr/bin/env bash
# Quality runs of the in-library PPO on the reference environments (results go to
# BENCHMARKS.md). CartPole-v1: 20 seeds x 100k steps, target mean return of the last 100
# training episodes >= 475 on every seed. Pendulum-v1: 3 seeds x 500k steps, target >= -300
# on at least 2. Each environment uses its own preset (`--preset cartpole|pendulum`).
#
#   scripts/rl_check.sh [cartpole|pendulum|all]     (default: all)
set -euo pipefail
cd "$(dirname "$0")/.."
which="${1:-all}"
cargo build --release --quiet
aero=target/release/aero

run() { # env steps seeds... ; prints one line per seed and the pass count
    local env=$1 steps=$2 target=$3; shift 3
    local pass=0 total=0
    echo "== $env: $steps steps per seed, preset $env, 8 envs (target >= $target)"
    for seed in "$@"; do
        local out
        out=$("$aero" rl-check --env "$env" --steps "$steps" --seed "$seed" --json)
        echo "seed $seed: $out"
        total=$((total + 1))
        if python3 -c "import json,sys; d=json.loads(sys.argv[1]); sys.exit(0 if d['mean_return_last_100'] is not None and d['mean_return_last_100'] >= $target else 1)" "$out"; then
            pass=$((pass + 1))
        fi
    done
    echo "$env: $pass of $total seeds reached $target"
}

case "$which" in
    cartpole|all) run cartpole 100000 475 $(seq 1 20) ;;
esac
case "$which" in
    pendulum|all) run pendulum 500000 -300 1 2 3 ;;
esac
