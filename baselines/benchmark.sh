#!/usr/bin/env bash
# Reproduces every number in results/baselines/*.json, BASELINES.md and the plots.
# Budgets are environment variables (the committed results used the defaults below on
# the 2-core build machine). Each run is skipped when its result.json exists, so the
# script resumes where it stopped; two runs go at a time (JOBS).
#
#   bash baselines/benchmark.sh            # everything (about 1 h on 2 cores)
#   STAGES="offline" bash baselines/benchmark.sh
set -euo pipefail
PY=${PY:-.venv/bin/python}
NAVDATA=${NAVDATA:-.venv/bin/navdata}
DATA=${DATA:-out/data}
RUNS=${RUNS:-out/runs}
RUNS_ALL=${RUNS_ALL:-out/runs-universal} # runs on all four families (outside the regimes' report)
RUNS_WALL=${RUNS_WALL:-out/runs-walltime} # pretrain-per alone on the machine, to the target
RUNS_PREC=${RUNS_PREC:-out/runs-precision} # pretrain-per in fp32 and bf16, side by side
EXPERT_EPISODES=${EXPERT_EPISODES:-200}   # corridor-/universal-expert-v1 (the paper's data)
NOISY_EPISODES=${NOISY_EPISODES:-6000}    # corridor-noisy-v1 (the regimes' data)
UNIVERSAL_EPISODES=${UNIVERSAL_EPISODES:-2000} # universal-noisy-v1 (all four families)
OFFLINE_UPDATES=${OFFLINE_UPDATES:-5000}  # updates of every offline-only run (Table I)
PRETRAIN_UPDATES=${PRETRAIN_UPDATES:-20000} # offline updates of pretrain-per
ONLINE_ENV_STEPS=${ONLINE_ENV_STEPS:-30000} # online env steps of every regime
SEEDS=${SEEDS:-"0 1 2"}
JOBS=${JOBS:-2}
STAGES=${STAGES:-"data lr regimes long universal offline leaderboard report walltime precision"}

run() {  # run OUT ARGS...: one training run unless it already finished (in the background)
  local out=$1; shift
  [ -f "$out/result.json" ] && return 0
  while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n; done
  mkdir -p "$(dirname "$out")"
  nice -n 10 "$PY" -m baselines.train --out "$out" "$@" > "$out.log" 2>&1 &
}

has() { [[ " $STAGES " == *" $1 "* ]]; }

if has data; then
  for preset in corridor-expert-v1 universal-expert-v1; do
    [ -d "$DATA/$preset" ] || "$NAVDATA" generate --preset "$preset" \
      --episodes "$EXPERT_EPISODES" --out "$DATA/$preset"
  done
  [ -d "$DATA/corridor-noisy-v1" ] || "$NAVDATA" generate --preset corridor-noisy-v1 \
    --episodes "$NOISY_EPISODES" --workers 2 --out "$DATA/corridor-noisy-v1"
  [ -d "$DATA/universal-noisy-v1" ] || "$NAVDATA" generate --preset universal-noisy-v1 \
    --episodes "$UNIVERSAL_EPISODES" --workers 2 --out "$DATA/universal-noisy-v1"
fi

if has lr; then  # the evidence for the default learning rate
  [ -f results/baselines/lr_sweep.json ] || nice -n 10 "$PY" -m baselines.lr_sweep \
    --dataset "$DATA/corridor-expert-v1" --updates 300 --rates 3e-6,3e-4,1e-3 \
    --out results/baselines/lr_sweep.json
fi

# The same learner in every regime (TD3+BC, alpha 0.3: pure TD3 fine-tuning of a
# pre-trained actor fell to the scratch level, docs/baselines.md), only the
# initialisation and the replay differ; plus plain TD3 from scratch as the paper's
# baseline. Data: corridor-noisy-v1 (the expert with D4RL-style action noise).
learner=(--bc-alpha 0.3 --reward-scale 0.1 --num-envs 16 --log-every 100 --final-eval-all true)
common=("${learner[@]}" --dataset "$DATA/corridor-noisy-v1" --online-env-steps "$ONLINE_ENV_STEPS"
        --eval-every 50)

if has regimes; then
  for seed in $SEEDS; do
    run "$RUNS/pretrain-per-td3bc-s$seed" --algo td3bc --regime pretrain-per \
      --offline-updates "$PRETRAIN_UPDATES" "${common[@]}" --seed "$seed"
    for regime in scratch per-expert rlpd; do
      run "$RUNS/$regime-td3bc-s$seed" --algo td3bc --regime "$regime" "${common[@]}" \
        --seed "$seed"
    done
    run "$RUNS/scratch-td3-s$seed" --algo td3 --regime scratch "${common[@]}" --seed "$seed"
  done
  wait
fi

if has long; then  # the expert buffer alone with 4x the env steps: same compute as the method?
  run "$RUNS/per-expert-td3bc-long-s0" --algo td3bc --regime per-expert "${learner[@]}" \
    --dataset "$DATA/corridor-noisy-v1" --online-env-steps $((4 * ONLINE_ENV_STEPS)) \
    --eval-every 200 --seed 0
  wait
fi

if has precision; then  # --precision bf16 against fp32: the same pretrain-per run in both,
  wait                  # each seed's pair running at the same time (the same load for both)
  for seed in $SEEDS; do
    for prec in fp32 bf16; do
      run "$RUNS_PREC/pretrain-per-td3bc-$prec-s$seed" --algo td3bc --regime pretrain-per \
        --offline-updates "$PRETRAIN_UPDATES" "${common[@]}" --precision "$prec" --seed "$seed"
    done
    wait
  done
fi

if has walltime; then  # the pipeline's wall time with the machine to itself: one run at a
  wait                 # time, each stopping at the target (run it with nothing else running)
  for seed in $SEEDS; do
    run "$RUNS_WALL/pretrain-per-td3bc-s$seed" --algo td3bc --regime pretrain-per \
      --offline-updates "$PRETRAIN_UPDATES" "${common[@]}" --stop-at-target true --seed "$seed"
    wait
  done
fi

if has universal; then  # the method on all four families: their data, their training worlds
  run "$RUNS_ALL/pretrain-per-td3bc-all-s0" --algo td3bc --regime pretrain-per "${learner[@]}" \
    --dataset "$DATA/universal-noisy-v1" --env-family all --eval-family all \
    --online-env-steps "$ONLINE_ENV_STEPS" --eval-every 200 --seed 0
  wait
fi

if has offline; then  # Algorithm 1 alone, every algorithm on every dataset (paper Table I)
  for ds in corridor-expert-v1 universal-expert-v1; do
    for algo in td3 ddpg sac td3bc; do
      run "$RUNS/offline-$algo-$ds-s0" --algo "$algo" --regime offline --dataset "$DATA/$ds" \
        --offline-updates "$OFFLINE_UPDATES" --log-every 100 --seed 0
    done
    # behaviour cloning through the same loop (TD3+BC with alpha = 0)
    run "$RUNS/offline-bc-$ds-s0" --algo td3bc --bc-alpha 0 --regime offline \
      --dataset "$DATA/$ds" --offline-updates "$OFFLINE_UPDATES" --log-every 100 --seed 0
  done
  # the paper's TD3 on the noisy data (does action coverage fix offline TD3?); the
  # regimes' pre-training objective (TD3+BC, alpha 0.3) is the pretrain-per runs' offline
  # phase, evaluated at their switch
  run "$RUNS/offline-td3-corridor-noisy-v1-s0" --algo td3 --regime offline \
    --dataset "$DATA/corridor-noisy-v1" --offline-updates "$OFFLINE_UPDATES" --log-every 100 \
    --seed 0
  run "$RUNS/offline-td3bc0.3-universal-noisy-v1-s0" --algo td3bc --bc-alpha 0.3 \
    --regime offline --dataset "$DATA/universal-noisy-v1" --offline-updates "$PRETRAIN_UPDATES" \
    --log-every 100 --seed 0
  wait
fi

if has leaderboard; then  # zero-shot on the test suite, into LEADERBOARD.md's results/
  test_eval() {  # test_eval NAME CHECKPOINT_DIR: publish the weights, then score that copy
    local pub="results/baselines/policies/$1"
    if [ ! -f "$pub/actor.safetensors" ]; then
      mkdir -p "$pub" && cp "$2"/{actor.safetensors,actor.json,config.json} "$pub/"
    fi
    [ -f "results/baselines/test-$1/summary.json" ] || "$NAVDATA" eval --policy "$pub" \
      --suite navdata-v1-test --name "$1" --out "results/baselines/test-$1"
  }
  # the corridor-trained method, its final fine-tuned actor (seed 0)
  test_eval pretrain-per-td3bc-corridor-s0 "$RUNS/pretrain-per-td3bc-s0/checkpoint"
  # the best val-corridor actor of any run, and the actor trained on all four families
  best=$("$PY" -m baselines.report --runs "$RUNS" --print-best)  # RUN/best/actor.safetensors
  test_eval "best-$(basename "$(dirname "$(dirname "$best")")")" "$(dirname "$best")"
  test_eval td3bc-universal-noisy-s0 "$RUNS/offline-td3bc0.3-universal-noisy-v1-s0/checkpoint"
  # the method trained on all four families (offline on universal-noisy-v1, online in all)
  test_eval pretrain-per-td3bc-all-s0 "$RUNS_ALL/pretrain-per-td3bc-all-s0/checkpoint"
fi

if has report; then
  "$PY" -m baselines.report --runs "$RUNS" --out results/baselines
fi
