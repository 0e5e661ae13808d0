#!/usr/bin/env bash
# Reproduces every number in results/baselines/*.json, BASELINES.md and the plots.
# Budgets are environment variables (the committed results used the defaults below on a
# shared 2-core machine). Each run is skipped when its result.json exists, so the script
# resumes where it stopped.
#
#   bash baselines/benchmark.sh            # everything
#   STAGES="offline" bash baselines/benchmark.sh
set -euo pipefail
PY=${PY:-.venv/bin/python}
NAVDATA=${NAVDATA:-.venv/bin/navdata}
DATA=${DATA:-out/data}
RUNS=${RUNS:-out/runs}
EPISODES=${EPISODES:-200}                # episodes per generated dataset
OFFLINE_UPDATES=${OFFLINE_UPDATES:-2000} # updates of every offline-only run
PRETRAIN_UPDATES=${PRETRAIN_UPDATES:-1000} # offline updates of pretrain-per
ONLINE_ENV_STEPS=${ONLINE_ENV_STEPS:-4000}
SEEDS=${SEEDS:-"0 1 2"}
STAGES=${STAGES:-"data lr offline-corridor regimes offline-universal long bc leaderboard report"}

run() {  # run OUT ARGS...: one training run unless it already finished
  local out=$1; shift
  [ -f "$out/result.json" ] && return 0
  nice -n 10 "$PY" -m baselines.train --out "$out" "$@"
}

has() { [[ " $STAGES " == *" $1 "* ]]; }

if has data; then
  for preset in corridor-expert-v1 universal-expert-v1; do
    [ -d "$DATA/$preset" ] || "$NAVDATA" generate --preset "$preset" --episodes "$EPISODES" \
      --out "$DATA/$preset"
  done
fi

if has lr; then  # the evidence for the default learning rate
  [ -f results/baselines/lr_sweep.json ] || nice -n 10 "$PY" -m baselines.lr_sweep \
    --dataset "$DATA/corridor-expert-v1" --updates 300 --rates 3e-6,3e-4,1e-3 \
    --out results/baselines/lr_sweep.json
fi

offline() {  # offline DATASET: Algorithm 1 for every algorithm, then every val family
  for algo in td3bc td3 ddpg sac; do
    run "$RUNS/offline-$algo-$1-s0" --algo "$algo" --regime offline --dataset "$DATA/$1" \
      --offline-updates "$OFFLINE_UPDATES" --log-every 100 \
      --seed 0
  done
}

if has offline-corridor; then
  offline corridor-expert-v1
  # ablation: TD3+BC with alpha = 0, i.e. behaviour cloning through the same loop
  run "$RUNS/offline-bc-corridor-expert-v1-s0" --algo td3bc --bc-alpha 0 --regime offline \
    --dataset "$DATA/corridor-expert-v1" --offline-updates "$OFFLINE_UPDATES" --log-every 100 \
    --seed 0
fi

if has regimes; then
  for seed in $SEEDS; do
    for regime in pretrain-per per-expert scratch rlpd; do
      run "$RUNS/$regime-td3-s$seed" --algo td3 --regime "$regime" \
        --dataset "$DATA/corridor-expert-v1" --offline-updates "$PRETRAIN_UPDATES" \
        --online-env-steps "$ONLINE_ENV_STEPS" --num-envs 16 --eval-every 50 \
        --log-every 100 --final-eval-all false --seed "$seed"
    done
  done
fi

has offline-universal && offline universal-expert-v1

if has long; then  # one pretrain-per run with a 3x / 4x larger budget
  run "$RUNS/long-pretrain-per-td3-s0" --algo td3 --regime pretrain-per \
    --dataset "$DATA/corridor-expert-v1" --offline-updates 3000 --online-env-steps 16000 \
    --num-envs 16 --eval-every 100 --log-every 100 --final-eval-all false --seed 0
fi

if has bc; then  # longer behaviour cloning, then the method's fine-tuning from it
  for seed in $SEEDS; do
    run "$RUNS/offline-bc8k-corridor-expert-v1-s$seed" --algo td3bc --bc-alpha 0 \
      --regime offline --dataset "$DATA/corridor-expert-v1" --offline-updates 8000 \
      --log-every 100 --seed "$seed"
    run "$RUNS/pretrain-per-from-bc8k-td3-s$seed" --algo td3 --regime pretrain-per \
      --init-from "$RUNS/offline-bc8k-corridor-expert-v1-s$seed/checkpoint" \
      --dataset "$DATA/corridor-expert-v1" --online-env-steps 8000 --num-envs 16 \
      --eval-every 50 --log-every 100 --final-eval-all false --seed "$seed"
  done
fi

if has leaderboard; then  # zero-shot on the test suite, into LEADERBOARD.md's results/
  test_eval() {  # test_eval NAME WEIGHTS
    [ -f "results/baselines/test-$1/summary.json" ] || "$NAVDATA" eval --policy "$2" \
      --suite navdata-v1-test --name "$1" --out "results/baselines/test-$1"
  }
  test_eval td3-pretrain-per-corridor "$RUNS/pretrain-per-td3-s0/checkpoint/actor.safetensors"  # the final fine-tuned actor
  best=$("$PY" -m baselines.report --runs "$RUNS" --print-best)  # RUN/best/actor.safetensors
  test_eval "best-$(basename "$(dirname "$(dirname "$best")")")" "$best"
fi

if has report; then
  "$PY" -m baselines.report --runs "$RUNS" --out results/baselines
fi
