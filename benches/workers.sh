#!/usr/bin/env bash
# Jobs per minute with 1, 2 and 4 `swarm worker` processes (one slot each) on one
# store (docs/benchmarks.md, "Workers"): a batch of CELLS cells (fd_hmarl, V4,
# EPISODES episodes, a 1-episode protocol evaluation; one yardsticks job more) is queued on a
# server that trains nothing, then K workers drain it. SWARM_DB=postgres://.../DB
# uses that database (dropped and created for each K); else a SQLite file.
#   benches/workers.sh [CELLS=24] [EPISODES=20]
set -euo pipefail
CELLS=${1:-24}
EPISODES=${2:-20}
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/swarm-arena/target}"
[ -n "${NO_BUILD:-}" ] || cargo build --release -q -p swarm --bin swarm
BIN=$CARGO_TARGET_DIR/release/swarm
TMP=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$TMP"' EXIT
for K in 1 2 4; do
  if [ -n "${SWARM_DB:-}" ]; then
    base=${SWARM_DB%/*}
    psql -q "$SWARM_DB" -c "DROP DATABASE IF EXISTS swarm_bench_workers" -c "CREATE DATABASE swarm_bench_workers"
    DB="$base/swarm_bench_workers"
  else
    DB="sqlite://$TMP/k$K.db?mode=rwc"
  fi
  "$BIN" serve --addr 127.0.0.1:0 --json --workers 0 --battle-slots 0 --no-demo --db "$DB" --data "$TMP/data$K" >"$TMP/serve$K.out" 2>/dev/null &
  SERVE=$!
  for _ in $(seq 100); do [ -s "$TMP/serve$K.out" ] && break; sleep 0.1; done
  ADDR=$(sed -E 's/.*"listening":"([^"]+)".*/\1/' "$TMP/serve$K.out")
  BATCH=$(curl -sf -H 'content-type: application/json' -d "{\"methods\":[\"fd_hmarl\"],\"scenarios\":[\"v4\"],\"seeds\":$CELLS,\"episodes\":$EPISODES,\"eval\":{\"episodes\":1,\"batches\":1,\"seed\":1000},\"bound_tries\":0,\"overrides\":[\"train.updates_per_episode=1\",\"train.batch=4\"]}" "http://$ADDR/api/v1/batches" | sed -E 's/^\{"id":([0-9]+).*/\1/')
  START=$(date +%s.%N)
  PIDS=""
  for _ in $(seq "$K"); do
    "$BIN" worker --db "$DB" --data "$TMP/data$K" --slots 1 >/dev/null 2>&1 &
    PIDS="$PIDS $!"
  done
  until curl -sf "http://$ADDR/api/v1/batches/$BATCH" | grep -q '"status":"finished"'; do sleep 0.2; done
  END=$(date +%s.%N)
  kill $PIDS $SERVE 2>/dev/null; wait $PIDS $SERVE 2>/dev/null || true
  python3 -c "s=$END-$START; j=$CELLS+1; print('{\"workers\":$K,\"jobs\":%d,\"seconds\":%.1f,\"jobs_per_minute\":%.0f}' % (j, s, j/s*60))"
done
