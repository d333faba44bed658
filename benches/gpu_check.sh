#!/usr/bin/env bash
# The GPU backend check, as one short script: the wgpu tests (same outputs and train
# step as the CPU, a monotone mixer, a run that moves between devices), then the
# train-step benchmark on both devices side by side, then a short V12 training on
# the GPU. Prints one line per result; writes the JSON lines to $OUT/gpu_check.jsonl
# when $OUT is set.
#
# The device machines reach no registry, so build here and carry the binaries
# (stripped and packed with xz: about 18 MB, under the 64 MiB a run can carry):
#   benches/gpu_check.sh build          # -> target/gpu-check/bin.tar.xz
#   benches/gpu_check.sh run            # on the machine with the GPU (or here)
# Without a GPU, Mesa's lavapipe (Debian's `mesa-vulkan-drivers`) serves as the
# wgpu adapter, so `run` also works here: the results are then checks, not timings.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/gpu-check
out="${OUT:-$bin}"

case "${1:-}" in
  build)
    export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
    cargo build --release --locked -p swarm --features wgpu
    tests=$(cargo test --release --locked -p swarm-learn --features wgpu --test wgpu \
      --no-run --message-format=json |
      sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -1)
    mkdir -p "$bin"
    cp "$CARGO_TARGET_DIR/release/swarm" "$bin/swarm"
    cp "$tests" "$bin/wgpu-tests"
    strip "$bin/swarm" "$bin/wgpu-tests"
    tar -C "$bin" -cJf "$bin/bin.tar.xz" swarm wgpu-tests
    rm "$bin/swarm" "$bin/wgpu-tests"
    ls -l "$bin"
    ;;
  run)
    [ -x "$bin/swarm" ] || tar -C "$bin" -xJf "$bin/bin.tar.xz"
    mkdir -p "$out"
    log="$out/gpu_check.jsonl"
    : >"$log"
    command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
    echo "== wgpu tests"
    "$bin/wgpu-tests" --test-threads 1
    echo "== train step, cpu and wgpu side by side (ms)"
    for scenario in v4 v12; do
      for device in cpu wgpu; do
        line=$("$bin/swarm" bench train --method ours --scenario "$scenario" --device "$device" --json)
        echo "{\"scenario\":\"$scenario\",\"device\":\"$device\",\"bench\":$line}" | tee -a "$log"
      done
    done
    echo "== V12 training on wgpu, ${EPISODES:-10} episodes"
    "$bin/swarm" train --method ours --scenario v12 --episodes "${EPISODES:-10}" --seed 0 \
      --device wgpu --out "$out/v12-wgpu" --json | tail -1 | tee -a "$log"
    ;;
  *)
    echo "usage: benches/gpu_check.sh build|run" >&2
    exit 2
    ;;
esac
