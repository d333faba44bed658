#!/usr/bin/env bash
# The low levels on held-out navigation tasks and in expert-vs-expert battles.
# Usage: docs/results/lowlevel/measure.sh [PILOT_DIR] > docs/results/lowlevel/measure.jsonl
# One JSON line per (low level, scale, task): `swarm eval-lowlevel` on 20 navigation
# episodes from seed 1e9 (random goals 3-12 m in 200 steps; 3-30 m in 300 steps, the
# default task; the macro-actions' subgoals), and `swarm sim` expert against expert
# on 200 battles from seed 1000; then the yardsticks (`swarm eval --policy`) on the
# Table II protocol's 100 layouts from seed 1000 with each low level.
set -euo pipefail
swarm=${SWARM:-target/release/swarm}
pilot=${1:-docs/results/lowlevel/pilot-v4-far}
for ll in planner "learned:$pilot"; do
  for scale in v4 v8; do
    "$swarm" eval-lowlevel --lowlevel "$ll" --scenario "$scale" --json --set task.goal_max=12 --set task.goal_steps=200 \
      | sed 's/^{/{"task":"goals 3-12 m",/'
    "$swarm" eval-lowlevel --lowlevel "$ll" --scenario "$scale" --json | sed 's/^{/{"task":"goals 3-30 m",/'
    "$swarm" eval-lowlevel --lowlevel "$ll" --scenario "$scale" --json --goals macro | sed 's/^{/{"task":"macro-action subgoals",/'
    "$swarm" sim --scenario "$scale" --episodes 200 --seed 1000 --json --set "lowlevel=$ll" | tail -1 \
      | sed "s|^{|{\"task\":\"battles, expert vs expert\",\"lowlevel\":\"$ll\",\"scenario\":\"$scale\",|"
  done
done
for ll in planner "learned:$pilot"; do
  for scale in v4 v8; do
    for policy in random chase rule; do
      "$swarm" eval --policy "$policy" --scenario "$scale" --episodes 10 --batches 10 --seed 1000 --json \
        --set "lowlevel=$ll" | sed "s|^{|{\"task\":\"yardstick\",\"lowlevel\":\"$ll\",|"
    done
  done
done
