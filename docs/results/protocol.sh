#!/usr/bin/env bash
# Trains `ours` for 90 episodes per seed and evaluates each run with the paper's
# Table II protocol (greedy, fresh layouts, 10 batches of 10 episodes).
# Usage: docs/results/protocol.sh OUT_DIR SCALE SEED [SEED ...]
# Writes OUT_DIR/ours-SCALE-sSEED/ (run folders) and prints one JSON line per run.
set -euo pipefail
out=$1; scale=$2; shift 2
swarm=${SWARM:-target/release/swarm}
mkdir -p "$out"
for seed in "$@"; do
  dir="$out/ours-$scale-s$seed"
  rm -rf "$dir"
  start=$(date +%s.%N)
  "$swarm" train --method ours --scenario "$scale" --episodes 90 --seed "$seed" --out "$dir" --json > "$dir.train.jsonl"
  end=$(date +%s.%N)
  eval=$("$swarm" eval --checkpoint "$dir" --episodes 10 --batches 10 --seed 1000 --json)
  echo "{\"scale\":\"$scale\",\"seed\":$seed,\"train_seconds\":$(echo "$end - $start" | bc),\"eval\":$eval}"
done
