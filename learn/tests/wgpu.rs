//! The GPU backend (`--features wgpu`, `--device wgpu`) against the flex CPU backend:
//! the same weights give the same outputs, the same train step and a monotone mixer,
//! and a run trained on one device resumes and evaluates on the other.
//!
//! Built only with the feature: `cargo test -p swarm-learn --features wgpu --test wgpu`.
//! Any Vulkan, Metal or DX12 adapter serves, a CPU one included (Mesa's lavapipe,
//! Debian's `mesa-vulkan-drivers`), so this check runs without a GPU as well;
//! `benches/gpu_check.sh` runs it with the benchmarks on a machine that has one.
#![cfg(feature = "wgpu")]

use burn::prelude::*;
use rand::SeedableRng;
use swarm_learn::{RunSpec, Trainer};

mod common;
use common::{actor_output, temp, tiny};

fn wgpu() -> Device {
    swarm_learn::trainer::device("wgpu").unwrap()
}

/// Float agreement between two backends: summation order differs, so not bit for bit.
fn assert_close(what: &str, a: &[f32], b: &[f32], tol: f32) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (1.0 + x.abs().max(y.abs())),
            "{what}[{k}]: cpu {x} against wgpu {y}"
        );
    }
}

#[test]
fn a_run_trained_on_wgpu_matches_the_cpu_and_resumes_on_it() {
    let overrides = tiny(&["train.batch=4", "train.episodes=6"]);
    let spec = RunSpec::new("ours", "v2", "paper", 11, &overrides).unwrap();
    let mut gpu = Trainer::new(spec, &wgpu()).unwrap();
    let mut updates = 0;
    for _ in 0..3 {
        let m = gpu.train_episode().unwrap();
        if let Some(loss) = m.loss {
            assert!(loss.is_finite(), "wgpu loss {loss}");
            updates += 1;
        }
    }
    assert!(updates > 0, "no train step ran on wgpu");
    let dir = temp("checkpoint");
    gpu.save(&dir).unwrap();

    let mut on_cpu = Trainer::resume(&dir, &Device::flex()).unwrap();
    let mut on_gpu = Trainer::resume(&dir, &wgpu()).unwrap();
    assert_close(
        "actor output",
        &actor_output(&on_cpu),
        &actor_output(&on_gpu),
        1e-4,
    );

    // One train step on the same batch: the same loss, gradient norm and outputs after it.
    let t = &on_cpu.learner.cfg.train;
    let (b, seq) = (t.batch, t.seq_len);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let batch = on_cpu.buffer.sample(b, seq, &mut rng).expect("a batch");
    let c = on_cpu.learner.train_step(&batch);
    let g = on_gpu.learner.train_step(&batch);
    for (name, x, y) in [
        ("loss", c.loss, g.loss),
        ("td_loss", c.td_loss, g.td_loss),
        ("agent_loss", c.agent_loss, g.agent_loss),
        ("grad_norm", c.grad_norm, g.grad_norm),
    ] {
        assert_close(name, &[x], &[y], 1e-3);
    }
    assert_close(
        "actor output after the step",
        &actor_output(&on_cpu),
        &actor_output(&on_gpu),
        1e-3,
    );

    // The rest of the run continues on the CPU from the GPU's checkpoint.
    while !on_cpu.is_finished() {
        let m = on_cpu.train_episode().unwrap();
        assert!(m.loss.is_none_or(f32::is_finite));
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_mixer_is_monotone_on_wgpu() {
    common::assert_mixer_monotone(&wgpu().autodiff(), 3);
}
