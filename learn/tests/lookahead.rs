//! The lookahead targets end to end: a training episode with `train.lookahead_share`
//! = 1 plays out the valid actions of every decision with a choice, the values reach
//! the replay buffer, a checkpoint keeps them, and the lookahead loss trains the Q
//! differences towards theirs.

use burn::prelude::*;
use swarm_learn::{RunSpec, Trainer};

mod common;
use common::{temp, tiny};

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn every_decision_with_a_choice_is_played_out_and_trains_the_q_differences() {
    let sets = tiny(&[
        "train.lookahead_share=1",
        "macro_actions.targeted=true",
        "train.episodes=2",
        "world.episode_steps=300",
    ]);
    let spec = RunSpec::new("ours", "v4", "paper", 5, &sets).unwrap();
    let mut t = Trainer::new(spec, &Device::flex()).unwrap();
    t.train_episode().unwrap();
    let na = t.learner.dims.actions;
    let (mut played, mut choices) = (0, 0);
    for p in t.buffer.episodes().flat_map(|e| &e.points) {
        for i in 0..4 {
            let avail = &p.avail[i * na..(i + 1) * na];
            let choice = p.decided[i] && avail.iter().filter(|&&x| x).count() >= 2;
            choices += usize::from(choice);
            let row = (!p.lookahead.is_empty()).then(|| &p.lookahead[i * na..(i + 1) * na]);
            match row {
                // Played out: exactly the available actions have values.
                Some(g) if choice => {
                    for (a, v) in g.iter().enumerate() {
                        assert_eq!(v.is_nan(), !avail[a], "action {a}: {v}");
                    }
                    played += 1;
                }
                Some(g) => assert!(g.iter().all(|v| v.is_nan()), "no playout: {g:?}"),
                None => assert!(!choice, "a decision with a choice not played out"),
            }
        }
    }
    assert!(played > 0 && played == choices, "{played} of {choices}");

    // A checkpoint keeps the values, bit for bit.
    let dir = temp("lookahead");
    t.save(&dir).unwrap();
    let back = Trainer::resume(&dir, &Device::flex()).unwrap();
    let flat = |t: &Trainer| -> Vec<u32> {
        t.buffer
            .episodes()
            .flat_map(|e| &e.points)
            .flat_map(|p| bits(&p.lookahead))
            .collect()
    };
    assert_eq!(flat(&back), flat(&t));
    std::fs::remove_dir_all(dir).ok();

    // Updates on one batch reduce the lookahead loss.
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(2);
    let batch = t.buffer.sample(8, 3, &mut rng).unwrap();
    let first = t.learner.loss(&batch).1.lookahead_loss;
    assert!(first > 0.0, "{first}");
    for _ in 0..60 {
        t.learner.train_step(&batch);
    }
    let last = t.learner.loss(&batch).1.lookahead_loss;
    assert!(last < 0.5 * first, "{first} -> {last}");
}

#[test]
fn without_a_share_nothing_is_played_out_and_the_run_is_unchanged() {
    let run = |extra: &[&str]| {
        let spec = RunSpec::new("ours", "v4", "paper", 5, &tiny(extra)).unwrap();
        let mut t = Trainer::new(spec, &Device::flex()).unwrap();
        let m: Vec<_> = (0..2)
            .map(|_| {
                let m = t.train_episode().unwrap();
                (m.ret, m.loss, m.decisions)
            })
            .collect();
        assert!(t
            .buffer
            .episodes()
            .all(|e| e.points.iter().all(|p| p.lookahead.is_empty())));
        m
    };
    // A weight without a share plays nothing out and changes nothing.
    assert_eq!(run(&[]), run(&["train.lookahead_weight=5"]));
}

#[test]
fn the_lookahead_is_refused_under_primitive_timing() {
    let err = RunSpec::new(
        "smarl",
        "v4",
        "paper",
        1,
        &tiny(&["train.lookahead_share=0.5"]),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("train.lookahead_share"), "{err}");
}

#[test]
fn valued_by_outcome_the_buffer_holds_outcomes_where_it_held_returns() {
    // The same episode with the two values: the same decisions are played out, and
    // where the return value holds a playout the outcome value holds win 1, draw 0 or
    // loss -1 (the playouts themselves are checked in `lookahead`'s unit tests).
    let values = |value: &str| {
        let sets = tiny(&[
            "train.lookahead_share=1",
            "train.episodes=1",
            "world.episode_steps=300",
            &format!("train.lookahead_value={value}"),
        ]);
        let spec = RunSpec::new("ours", "v4", "paper", 5, &sets).unwrap();
        let mut t = Trainer::new(spec, &Device::flex()).unwrap();
        t.train_episode().unwrap();
        t.buffer
            .episodes()
            .flat_map(|e| &e.points)
            .flat_map(|p| p.lookahead.clone())
            .collect::<Vec<f32>>()
    };
    let (ret, outcome) = (values("return"), values("outcome"));
    assert_eq!(ret.len(), outcome.len());
    assert!(ret.iter().any(|v| !v.is_nan()));
    for (r, o) in ret.iter().zip(&outcome) {
        assert_eq!(r.is_nan(), o.is_nan(), "{r} {o}");
        assert!(o.is_nan() || [-1.0, 0.0, 1.0].contains(o), "{o}");
    }
    assert!(ret.iter().any(|v| !v.is_nan() && v.fract() != 0.0));
}
