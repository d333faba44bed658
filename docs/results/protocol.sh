#!/usr/bin/env bash
# Trains `ours` for 90 episodes per seed (EPISODES=K for another count) and evaluates each run with the paper's
# Table II protocol (greedy, fresh layouts, 10 batches of 10 episodes).
# Usage: docs/results/protocol.sh OUT_DIR SCALE SEED [SEED ...]
# Writes OUT_DIR/ours-SCALE-sSEED/ (run folders) and prints one JSON line per run.
# WIDE=1 adds "eval_wide": the same policy on 1,000 fresh layouts (100 batches,
# seed 5000), whose win rate has a standard error near 1.5 points instead of the
# protocol's 4.6 (docs/results/learning.md, "Without foresight").
# Extra arguments for `swarm train` go in TRAIN_ARGS, e.g. TRAIN_ARGS="--set train.td_lambda=0.6".
set -euo pipefail
out=$1; scale=$2; shift 2
swarm=${SWARM:-target/release/swarm}
mkdir -p "$out"
for seed in "$@"; do
  dir="$out/ours-$scale-s$seed"
  rm -rf "$dir"
  start=$(date +%s.%N)
  # shellcheck disable=SC2086 # TRAIN_ARGS is a list of words
  "$swarm" train --method ours --scenario "$scale" --episodes "${EPISODES:-90}" --seed "$seed" --out "$dir" --json ${TRAIN_ARGS:-} > "$dir.train.jsonl"
  end=$(date +%s.%N)
  eval=$("$swarm" eval --checkpoint "$dir" --episodes 10 --batches 10 --seed 1000 --json)
  wide=""
  if [ "${WIDE:-0}" = 1 ]; then
    wide=",\"eval_wide\":$("$swarm" eval --checkpoint "$dir" --episodes 10 --batches 100 --seed 5000 --json)"
  fi
  echo "{\"scale\":\"$scale\",\"seed\":$seed,\"train_seconds\":$(echo "$end - $start" | bc),\"eval\":$eval$wide}"
done
