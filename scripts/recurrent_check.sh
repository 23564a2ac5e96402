#!/usr/bin/env bash
# CartPole without velocities (observation [x, θ]; needs memory), figures for BENCHMARKS.md:
#   aero  — `--preset cartpole-lstm` (recurrent) and `--preset cartpole` (feed-forward) on
#           `--env cartpole-novel`, 5 seeds x 200k steps; target: recurrent mean return of the
#           last 100 episodes >= 450 on at least 4 seeds, feed-forward clearly below;
#   sb3   — side by side in the same run: sb3-contrib's RecurrentPPO with rl-baselines3-zoo's
#           ppo_lstm preset for CartPoleNoVel-v1 (seeds 1, 2 x 100k steps), and aero's
#           cartpole-lstm on the same seeds and steps; target: aero >= 10x its steps/s.
# sb3-contrib, torch and gymnasium go from PyPI into a scratch venv ($SB3_VENV, default
# target/sb3-venv), never into the test venvs. $SIDE_STEPS (default 100000) sets the steps of
# the side-by-side runs; the load average is printed before each, as the machine is shared.
#
#   scripts/recurrent_check.sh [aero|sb3|all]     (default: all)
set -euo pipefail
cd "$(dirname "$0")/.."
which="${1:-all}"
cargo build --release --quiet
aero="${AERO:-target/release/aero}"

passes() { # json target
    python3 -c "import json,sys; d=json.loads(sys.argv[1]); r=d['mean_return_last_100']; sys.exit(0 if r is not None and r >= float(sys.argv[2]) else 1)" "$1" "$2"
}

if [ "$which" = aero ] || [ "$which" = all ]; then
    for preset in cartpole-lstm cartpole; do
        pass=0
        echo "== cartpole-novel, --preset $preset, 200000 steps, 8 envs (target >= 450)"
        for seed in 1 2 3 4 5; do
            out=$("$aero" rl-check --env cartpole-novel --preset "$preset" --steps 200000 --seed "$seed" --json)
            echo "seed $seed: $out"
            if passes "$out" 450; then pass=$((pass + 1)); fi
        done
        echo "$preset: $pass of 5 seeds reached 450"
    done
fi

if [ "$which" = sb3 ] || [ "$which" = all ]; then
    venv="${SB3_VENV:-target/sb3-venv}"
    if [ ! -x "$venv/bin/python" ]; then
        python3 -m venv "$venv"
        "$venv/bin/python" -m pip install --quiet --upgrade pip
        "$venv/bin/python" -m pip install --quiet sb3-contrib gymnasium
    fi
    "$venv/bin/python" -c "import sb3_contrib, stable_baselines3, torch; print('sb3-contrib', sb3_contrib.__version__, 'stable-baselines3', stable_baselines3.__version__, 'torch', torch.__version__)"
    side="${SIDE_STEPS:-100000}"
    echo "== side by side, $side steps, seeds 1 and 2 (aero first, then sb3-contrib, alternating)"
    for seed in 1 2; do
        echo "load average $(cut -d' ' -f1-3 /proc/loadavg)"
        echo "aero seed $seed: $("$aero" rl-check --env cartpole-novel --steps "$side" --seed "$seed" --json)"
        echo "load average $(cut -d' ' -f1-3 /proc/loadavg)"
        echo "sb3 seed $seed: $("$venv/bin/python" scripts/sb3_cartpole_novel.py "$side" "$seed")"
    done
fi
