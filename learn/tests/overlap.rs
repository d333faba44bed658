//! Overlapped acting (`train.overlap_acting`): each episode is played on a second
//! thread while the learner runs the updates of the episodes before it. The run is
//! exactly the sequential loop written out below, whichever thread finishes first:
//! episode e is played by the weights after the updates of calls 0..e-1, with the
//! generator `episode_seed(seed, 1, e)`, while call e's updates sample the buffer
//! without it; it joins the buffer after, and the last episode's updates follow it.
//! A resumed overlapped run continues exactly.

use burn::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use swarm_learn::episode::play;
use swarm_learn::{RunSpec, Trainer};
use swarm_sim::batch::episode_seed;

mod common;
use common::{actor_output, temp, tiny};

const EPISODES: u64 = 5;

fn spec(overlap: bool) -> RunSpec {
    let episodes = format!("train.episodes={EPISODES}");
    let overlap = format!("train.overlap_acting={overlap}");
    // Long enough episodes, and epsilon low enough, that what is played depends on
    // the weights and draws from the acting generator.
    let sets = tiny(&[
        &episodes,
        "train.updates_per_episode=3",
        "world.episode_steps=400",
        "train.eps_start=0.3",
        &overlap,
    ]);
    RunSpec::new("ours", "v4", "paper", 21, &sets).unwrap()
}

/// The overlapped loop, one thread, step by step: (return, outcome, losses) per episode.
fn written_out(t: &mut Trainer) -> Vec<(f32, String, Vec<f32>)> {
    let train = t.spec.learn.train.clone();
    let mut out = Vec::new();
    for e in 0..EPISODES {
        let policy = t.policy();
        let acting = t.spec.acting(t.epsilon_for(e), true);
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed(t.spec.seed, 1, e));
        let (result, episodes) = play(
            &mut t.env,
            &policy,
            t.progress.layout.as_ref(),
            episode_seed(t.spec.seed, 0, e),
            acting,
            &mut rng,
        )
        .unwrap();
        let mut losses = Vec::new();
        let mut update = |t: &mut Trainer| {
            for _ in 0..train.updates_per_episode {
                let Some(batch) = t.buffer.sample_from(
                    train.batch,
                    train.seq_len,
                    train.start,
                    train.burn_in,
                    &mut t.progress.rng,
                ) else {
                    break;
                };
                losses.push(t.learner.train_step(&batch).loss);
            }
        };
        update(t);
        for ep in episodes.into_iter().flatten() {
            t.buffer.push(ep);
        }
        if e + 1 == EPISODES {
            update(t);
        }
        t.progress.episode += 1;
        out.push((result.ret, result.outcome.name().to_string(), losses));
    }
    out
}

fn strip(m: &swarm_learn::EpisodeMetrics) -> (f32, String) {
    (m.ret, m.outcome.clone())
}

#[test]
fn overlapped_acting_is_the_sequential_loop_with_each_episode_sampled_one_later() {
    let mut overlapped = Trainer::new(spec(true), &Device::flex()).unwrap();
    let mut metrics = Vec::new();
    while !overlapped.is_finished() {
        metrics.push(overlapped.train_episode().unwrap());
    }
    let mut by_hand = Trainer::new(spec(false), &Device::flex()).unwrap();
    let expected = written_out(&mut by_hand);
    assert_eq!(metrics.len(), expected.len());
    for (m, (ret, outcome, losses)) in metrics.iter().zip(&expected) {
        assert_eq!(strip(m), (*ret, outcome.clone()), "episode {}", m.episode);
        let mean = (!losses.is_empty()).then(|| losses.iter().sum::<f32>() / losses.len() as f32);
        assert_eq!(m.loss, mean, "episode {}", m.episode);
    }
    // The first call has nothing to train on; the last catches up: every episode's
    // updates run.
    assert_eq!(metrics[0].loss, None);
    assert_eq!(overlapped.learner.updates, EPISODES * 3);
    assert_eq!(by_hand.learner.updates, EPISODES * 3);
    assert_eq!(actor_output(&overlapped), actor_output(&by_hand));
    assert_eq!(overlapped.buffer.len(), by_hand.buffer.len());

    // It is another run than the sequential one.
    let mut sequential = Trainer::new(spec(false), &Device::flex()).unwrap();
    while !sequential.is_finished() {
        sequential.train_episode().unwrap();
    }
    assert_eq!(sequential.learner.updates, EPISODES * 3);
    assert_ne!(actor_output(&sequential), actor_output(&overlapped));
}

#[test]
fn a_resumed_overlapped_run_continues_exactly() {
    let mut straight = Trainer::new(spec(true), &Device::flex()).unwrap();
    let mut all = Vec::new();
    while !straight.is_finished() {
        all.push(strip(&straight.train_episode().unwrap()));
    }
    let mut first = Trainer::new(spec(true), &Device::flex()).unwrap();
    let mut split = vec![
        strip(&first.train_episode().unwrap()),
        strip(&first.train_episode().unwrap()),
    ];
    let dir = temp("overlap-resume");
    first.save(&dir).unwrap();
    drop(first);
    let mut resumed = Trainer::resume(&dir, &Device::flex()).unwrap();
    assert!(resumed.spec.learn.train.overlap_acting);
    while !resumed.is_finished() {
        split.push(strip(&resumed.train_episode().unwrap()));
    }
    assert_eq!(split, all);
    assert_eq!(actor_output(&resumed), actor_output(&straight));
    std::fs::remove_dir_all(dir).ok();
}
