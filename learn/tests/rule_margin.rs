//! The rule margin loss end to end: its sides split each escape decision's available
//! actions by the rule read from the observation, the rule's escapes and chases weigh
//! half each, a checkpoint keeps its view, the loss trains the Q values to the rule's
//! side, and configs it could not read are refused.

use burn::prelude::*;
use swarm_learn::learner::rule_sides;
use swarm_learn::{RunSpec, Trainer};
use swarm_sim::MacroAction;

mod common;
use common::{temp, tiny};

fn trainer(extra: &[&str]) -> Trainer {
    let base = [
        "macro_actions.targeted=true",
        "perception.obs_time=true",
        "train.episodes=3",
        "world.episode_steps=300",
    ];
    let sets = tiny(&[&base[..], extra].concat());
    let spec = RunSpec::new("ours", "v4", "paper", 5, &sets).unwrap();
    Trainer::new(spec, &Device::flex()).unwrap()
}

#[test]
fn the_rule_sides_split_escape_decisions_and_the_loss_trains_the_q_values_to_them() {
    let mut t = trainer(&["train.rule_weight=1"]);
    let view = t.learner.rule.expect("a rule view with rule_weight > 0");
    assert_eq!((view.obs_features, view.time_feature), (9, 8));
    for _ in 0..3 {
        t.train_episode().unwrap();
    }

    // On many batches: the samples are exactly the decisions with escape and another
    // action available; the rule's side is escape where the rule, read from the
    // observation, escapes and every other available action where it chases; its
    // escapes and its chases weigh half each.
    let na = t.learner.dims.actions;
    let nf = t.learner.dims.obs_features;
    let escape = MacroAction::Escape.index();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(2);
    let (mut escapes, mut chases, mut both) = (0, 0, 0);
    let mut kept = None;
    for _ in 0..40 {
        let batch = t.buffer.sample(8, 3, &mut rng).unwrap();
        let sides = rule_sides(&batch, &view);
        let (mut e, mut c) = (0, 0);
        for (ai, &alive) in batch.alive.iter().enumerate() {
            let (s, k) = (ai / batch.n / (batch.t + 1), ai / batch.n % (batch.t + 1));
            let avail = &batch.avail[ai * na..(ai + 1) * na];
            let choice = avail.iter().enumerate().any(|(a, &ok)| ok && a != escape);
            let trained = batch.trains(s, k) && k < batch.t && batch.valid[s * (batch.t + 1) + k];
            let sample = trained && alive && batch.decided[ai] && avail[escape] && choice;
            let Some(sides) = &sides else {
                assert!(!sample);
                continue;
            };
            if !sample {
                assert_eq!(sides.weight[ai], 0.0);
                continue;
            }
            let obs = &batch.obs[ai * batch.obs_len..(ai + 1) * batch.obs_len];
            let rule_escapes = view.rule.escapes_observed(obs, nf, 8, 300);
            for (a, &ok) in avail.iter().enumerate() {
                let on_rule_side = ok && (a == escape) == rule_escapes;
                assert_eq!(sides.rule[ai * na + a], on_rule_side);
                assert_eq!(sides.other[ai * na + a], ok && !on_rule_side);
            }
            assert!(sides.weight[ai] > 0.0);
            *if rule_escapes { &mut e } else { &mut c } += 1;
        }
        let Some(sides) = sides else { continue };
        assert_eq!((sides.escapes, sides.chases), (e, c));
        let half = |escaping: bool| -> f32 {
            let mut sum = 0.0;
            for ai in 0..sides.weight.len() {
                if sides.weight[ai] > 0.0 && sides.rule[ai * na + escape] == escaping {
                    sum += sides.weight[ai];
                }
            }
            sum
        };
        let (we, wc) = (half(true), half(false));
        assert!((we + wc - 1.0).abs() < 1e-5, "{we} + {wc}");
        if e > 0 && c > 0 {
            assert!(
                (we - 0.5).abs() < 1e-5 && (wc - 0.5).abs() < 1e-5,
                "{we}, {wc}"
            );
            both += 1;
            kept.get_or_insert(batch);
        }
        escapes += e;
        chases += c;
    }
    assert!(
        escapes > 0 && chases > 0 && both > 0,
        "{escapes} escapes, {chases} chases"
    );

    // A checkpoint keeps the view.
    let dir = temp("rule-margin");
    t.save(&dir).unwrap();
    let back = Trainer::resume(&dir, &Device::flex()).unwrap();
    assert_eq!(back.learner.rule, t.learner.rule);
    std::fs::remove_dir_all(dir).ok();

    // The loss holds its term, and updates on one batch shrink it.
    let batch = kept.expect("a batch with rule samples");
    let stats = t.learner.loss(&batch).1;
    let sum = stats.td_loss + stats.agent_loss + stats.rule_loss;
    assert!(
        (stats.loss - sum).abs() <= 1e-4 * sum.abs().max(1.0),
        "{stats:?}"
    );
    let first = stats.rule_loss;
    assert!(first > 0.0, "{first}");
    for _ in 0..60 {
        t.learner.train_step(&batch);
    }
    let last = t.learner.loss(&batch).1.rule_loss;
    assert!(last < 0.5 * first, "{first} -> {last}");
}

#[test]
fn without_a_weight_there_is_no_rule_loss_and_the_run_is_unchanged() {
    let run = |extra: &[&str]| {
        let mut t = trainer(extra);
        assert!(t.learner.rule.is_none());
        (0..2)
            .map(|_| {
                let m = t.train_episode().unwrap();
                (m.ret, m.loss, m.decisions)
            })
            .collect::<Vec<_>>()
    };
    // The margin alone changes nothing.
    assert_eq!(run(&[]), run(&["train.rule_margin=3"]));
}

#[test]
fn a_rule_loss_that_cannot_read_its_rule_is_refused() {
    let refuse = |method: &str, sets: &[&str]| {
        RunSpec::new(method, "v4", "paper", 1, &tiny(sets))
            .unwrap_err()
            .to_string()
    };
    // The rule needs the time in the observation.
    let err = refuse("ours", &["train.rule_weight=1"]);
    assert!(
        err.contains("train.rule_weight") && err.contains("perception.obs_time"),
        "{err}"
    );
    // And macro-actions to choose between.
    let err = refuse(
        "smarl",
        &["train.rule_weight=1", "perception.obs_time=true"],
    );
    assert!(err.contains("train.rule_weight"), "{err}");
    for bad in ["train.rule_weight=-1", "train.rule_margin=0"] {
        let key = bad.split('=').next().unwrap();
        assert!(refuse("ours", &[bad]).contains(key), "{bad}");
    }
}
