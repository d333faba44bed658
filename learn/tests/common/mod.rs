//! Helpers the learn crate's integration tests share (each test file is its own
//! crate and uses a part of them).
#![allow(dead_code)]

use burn::prelude::*;
use burn::tensor::Distribution;
use swarm_learn::config::LearnConfig;
use swarm_learn::nets::mixer::TransformerMixer;
use swarm_learn::Trainer;

/// A tiny run (d 16, 2 heads, batches of 2 sequences of 3 decision points, 2 updates
/// per episode, 4 episodes of 60 steps), then `extra` overrides, which win.
pub fn tiny(extra: &[&str]) -> Vec<String> {
    [
        "network.d=16",
        "network.ff=32",
        "network.heads=2",
        "train.batch=2",
        "train.seq_len=3",
        "train.updates_per_episode=2",
        "train.episodes=4",
        "world.episode_steps=60",
    ]
    .iter()
    .chain(extra)
    .map(|s| s.to_string())
    .collect()
}

/// The actor's new hidden states and Q values for every agent of a fixed layout.
pub fn actor_output(t: &Trainer) -> Vec<f32> {
    let policy = t.policy();
    let mut env = swarm_sim::Env::new(t.scenario.clone(), Default::default()).unwrap();
    let obs = env.reset(99).unwrap();
    let h = vec![0.25f32; t.scenario.n * policy.hidden_size()];
    let (h2, q) = policy.act_all(&h, &obs.obs, &obs.state);
    h2.into_iter().chain(q).collect()
}

/// A fresh temporary folder path for this test process.
pub fn temp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("swarm-learn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// dQ_tot/dQ_i >= 0 and finite (by autodiff on `device`) for random agent Qs of scale
/// 1, 10, 100, ... (from 100 on the mixer's ELU sees inputs past e^x's f32 range),
/// hidden and hyper tokens and states, over `trials` draws; and some > 0.
pub fn assert_mixer_monotone(device: &Device, trials: usize) {
    // The backend's random draws are global: other tests' threads must not take any
    // between the seed and the last draw here.
    let _guard = swarm_learn::learner::init_lock();
    device.seed(3);
    let c = LearnConfig::load("ours", &[]).unwrap();
    let mixer = TransformerMixer::new(&c.network, 5, device);
    let (b, n, d, rows) = (16, 6, c.network.d, 12);
    for trial in 0..trials {
        let scale = 10f64.powi(trial as i32);
        let q = Tensor::<2>::random([b, n], Distribution::Uniform(-scale, scale), device)
            .require_grad();
        let h = Tensor::<3>::random([b, n, d], Distribution::Normal(0.0, 1.0), device);
        let hyper = Tensor::<3>::random([b, 3, d], Distribution::Normal(0.0, 1.0), device);
        let s = Tensor::<3>::random([b, rows, 5], Distribution::Uniform(-1.0, 1.0), device);
        let (q_tot, _) = mixer.forward(q.clone(), h, hyper, s);
        let grads = q_tot.sum().backward();
        let g = q
            .grad(&grads)
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(g.len(), b * n);
        assert!(
            g.iter().all(|v| v.is_finite()),
            "dQ_tot/dQ_i not finite in trial {trial} (|Q| up to {scale})"
        );
        assert!(
            g.iter().all(|v| *v >= 0.0),
            "dQ_tot/dQ_i < 0 in trial {trial}: {:?}",
            g.iter().cloned().fold(f32::MAX, f32::min)
        );
        assert!(g.iter().any(|v| *v > 0.0), "the mixer uses the agents' Q");
    }
}
