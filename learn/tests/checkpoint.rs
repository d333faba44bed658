//! Checkpoints: a round trip gives identical outputs, and a resumed run continues
//! exactly (counters, epsilon, weights) as an uninterrupted one.

use burn::prelude::*;
use swarm_learn::checkpoint;
use swarm_learn::{RunSpec, Trainer};

mod common;
use common::{actor_output, temp, tiny};

#[test]
fn a_checkpoint_round_trip_gives_identical_outputs() {
    let spec = RunSpec::new("ours", "v2", "paper", 4, &tiny(&[])).unwrap();
    let mut t = Trainer::new(spec, &Device::flex()).unwrap();
    t.train_episode().unwrap();
    t.train_episode().unwrap();
    let dir = temp("roundtrip");
    t.save(&dir).unwrap();
    let back = Trainer::resume(&dir, &Device::flex()).unwrap();
    assert_eq!(actor_output(&t), actor_output(&back));
    assert_eq!(back.learner.updates, t.learner.updates);
    assert_eq!(back.buffer.len(), t.buffer.len());
    let (_, p) = checkpoint::load_policy(&dir, &Device::flex()).unwrap();
    let mut env = swarm_sim::Env::new(t.scenario.clone(), Default::default()).unwrap();
    let obs = env.reset(99).unwrap();
    let h = vec![0.25f32; t.scenario.n * p.hidden_size()];
    let (h2, q) = p.act_all(&h, &obs.obs, &obs.state);
    assert_eq!(
        h2.into_iter().chain(q).collect::<Vec<_>>(),
        actor_output(&t)
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn resume_continues_exactly() {
    let spec = RunSpec::new("ours", "v2", "paper", 8, &tiny(&[])).unwrap();
    let mut straight = Trainer::new(spec.clone(), &Device::flex()).unwrap();
    let mut metrics_straight = Vec::new();
    while !straight.is_finished() {
        metrics_straight.push(straight.train_episode().unwrap());
    }
    let mut first = Trainer::new(spec, &Device::flex()).unwrap();
    let mut metrics_split = vec![
        first.train_episode().unwrap(),
        first.train_episode().unwrap(),
    ];
    let dir = temp("resume");
    first.save(&dir).unwrap();
    drop(first);
    let mut resumed = Trainer::resume(&dir, &Device::flex()).unwrap();
    assert_eq!(resumed.progress.episode, 2);
    assert_eq!(resumed.progress.epsilon, metrics_split[1].epsilon);
    while !resumed.is_finished() {
        metrics_split.push(resumed.train_episode().unwrap());
    }
    let strip = |v: &[swarm_learn::EpisodeMetrics]| {
        v.iter()
            .map(|m| {
                (
                    m.episode,
                    m.ret,
                    m.outcome.clone(),
                    m.epsilon,
                    m.loss,
                    m.decisions,
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&metrics_straight), strip(&metrics_split));
    assert_eq!(resumed.learner.updates, straight.learner.updates);
    assert_eq!(resumed.progress.env_steps, straight.progress.env_steps);
    assert_eq!(actor_output(&resumed), actor_output(&straight));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_folder_that_is_not_a_checkpoint_is_refused() {
    let dir = temp("empty");
    std::fs::create_dir_all(&dir).unwrap();
    let err = Trainer::resume(&dir, &Device::flex()).err().unwrap();
    assert!(err.to_string().contains("not a checkpoint folder"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}
