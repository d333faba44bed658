#!/usr/bin/env bash
# Server benchmarks (docs/benchmarks.md, "Server"): REST latency under an open-loop
# load of 1,000 requests/s, and the live WebSocket fanned out to 50 clients of 10
# battles. Run from the repository root; builds the release binary and the two
# load examples first. Prints one JSON line per measurement.
#   benches/server_load.sh [SECONDS_REST=20] [SECONDS_WS=60]
set -euo pipefail
REST_S=${1:-20}
WS_S=${2:-60}
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/swarm-arena/target}"
[ -n "${NO_BUILD:-}" ] || cargo build --release -q -p swarm --bin swarm --example load --example ws_fanout
BIN=$CARGO_TARGET_DIR/release
DATA=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$DATA"' EXIT

start() { # start DATA_DIR WORKERS -> sets ADDR
  "$BIN/swarm" serve --addr 127.0.0.1:0 --data "$1" --workers "$2" --json >"$1.out" 2>"$1.err" &
  for _ in $(seq 100); do [ -s "$1.out" ] && break; sleep 0.1; done
  ADDR=$(sed -E 's/.*"listening":"([^"]+)".*/\1/' "$1.out" | head -1)
}

# REST: 1,000 queued runs (no workers), then list and get.
start "$DATA/rest" 0
for seed in $(seq 0 999); do
  curl -sf -o /dev/null -H 'content-type: application/json' \
    -d "{\"method\":\"ours\",\"scenario\":\"v12\",\"episodes\":90,\"seed\":$seed}" "http://$ADDR/api/v1/runs"
done
"$BIN/examples/load" "http://$ADDR/api/v1/runs?limit=50" 1000 "$REST_S" 16
"$BIN/examples/load" "http://$ADDR/api/v1/runs/500" 1000 "$REST_S" 16
kill %1; wait %1 2>/dev/null || true

# WebSockets: 10 V12 expert battles at sim rate, each watched by 5 clients.
start "$DATA/ws" 0
IDS=""
for seed in $(seq 0 9); do
  id=$(curl -sf -H 'content-type: application/json' \
    -d "{\"scenario\":\"v12\",\"blue\":\"expert\",\"seed\":$seed,\"episodes\":1000,\"pace\":true}" \
    "http://$ADDR/api/v1/battles" | sed -E 's/^\{"id":([0-9]+).*/\1/')
  IDS="$IDS${IDS:+,}$id"
done
sleep 2
"$BIN/examples/ws_fanout" "$ADDR" battles "$IDS" 50 "$WS_S"
