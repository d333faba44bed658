//! Determinism: the same seed gives a bit-identical recording, a different seed a
//! different one, and the batched env gives the same trajectories on any thread count.

use swarm_sim::rollout::{play_episode, BlueKind};
use swarm_sim::{scenario_from, BatchEnv, Control, EnvOptions, Recording};

#[test]
fn the_same_seed_gives_an_identical_recording() {
    let sc = scenario_from("v8", "paper", None, &[]).unwrap();
    for blue in [BlueKind::Random, BlueKind::Expert] {
        let (_, a) = play_episode(&sc, blue, 0, 42, true).unwrap();
        let (_, b) = play_episode(&sc, blue, 0, 42, true).unwrap();
        let (_, c) = play_episode(&sc, blue, 0, 43, true).unwrap();
        let (a, b, c) = (a.unwrap(), b.unwrap(), c.unwrap());
        assert_eq!(a.digest(), b.digest());
        assert_ne!(a.digest(), c.digest());
        assert_eq!(a.frames.len() as u32, a.frames.last().unwrap().step + 1);
        // A recording survives a round trip through its file format.
        assert_eq!(Recording::from_json(&a.to_json()).unwrap(), a);
    }
}

#[test]
fn noise_is_seeded_too() {
    let sc = scenario_from("v4", "seed", None, &[]).unwrap();
    let (_, a) = play_episode(&sc, BlueKind::Random, 0, 5, true).unwrap();
    let (_, b) = play_episode(&sc, BlueKind::Random, 0, 5, true).unwrap();
    assert_eq!(a.unwrap().digest(), b.unwrap().digest());
}

fn batch_digests(threads: usize) -> Vec<u64> {
    let sc = scenario_from("v4", "paper", None, &[]).unwrap();
    let opts = EnvOptions {
        blue: Control::Expert,
        red: Control::Expert,
        record: true,
    };
    let mut batch = BatchEnv::new(sc, opts, 6, threads).unwrap();
    batch.reset_all(11).unwrap();
    for _ in 0..300 {
        if batch.envs().iter().all(|e| e.is_done()) {
            break;
        }
        let live: Vec<bool> = batch.envs().iter().map(|e| !e.is_done()).collect();
        if live.iter().all(|l| *l) {
            batch.step(&[]).unwrap();
        } else {
            for (k, env) in batch.envs_mut().iter_mut().enumerate() {
                if live[k] {
                    env.step(&[]).unwrap();
                }
            }
        }
    }
    batch
        .envs()
        .iter()
        .map(|e| e.recording().unwrap().digest())
        .collect()
}

#[test]
fn the_batched_env_is_identical_across_thread_counts() {
    let one = batch_digests(1);
    assert_eq!(one, batch_digests(2));
    assert_eq!(one, batch_digests(3));
    let mut unique = one.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), one.len(), "each env has its own seed");
}

#[test]
fn a_fixed_preference_plays_only_available_actions() {
    use swarm_sim::MacroAction::{Chase, Escape, Search, Support};
    let sc = scenario_from("v4", "paper", None, &[]).unwrap();
    for order in [
        [Escape, Chase, Support, Search],
        [Chase, Support, Search, Escape],
    ] {
        for seed in 0..5 {
            // `env.step` refuses a masked macro-action, so finishing proves validity.
            let (s, a) = play_episode(&sc, BlueKind::Prefer(order), 0, seed, true).unwrap();
            let (_, b) = play_episode(&sc, BlueKind::Prefer(order), 0, seed, true).unwrap();
            assert_eq!(a.unwrap().digest(), b.unwrap().digest(), "deterministic");
            assert!(s.steps > 0);
        }
    }
}
