//! The rule margin loss end to end: its sides split each escape decision's available
//! actions by the rule read from the observation, the rule's escapes weigh the escape
//! share of a batch and its chases the rest, a checkpoint keeps its view, the loss
//! trains the Q values to the rule's side, and configs it could not read are refused.

use burn::prelude::*;
use swarm_learn::learner::{rule_sides, RuleSides, RuleView};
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
    // observation, escapes and every other available action where it chases; at the
    // default share its escapes and its chases weigh half each.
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
        let (we, wc) = side_weights(&sides, na);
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

/// The summed weights of the samples where the rule escapes, and where it chases.
fn side_weights(sides: &RuleSides, na: usize) -> (f32, f32) {
    let escape = MacroAction::Escape.index();
    let (mut we, mut wc) = (0.0, 0.0);
    for (ai, &w) in sides.weight.iter().enumerate() {
        if sides.rule[ai * na + escape] {
            we += w;
        } else {
            wc += w;
        }
    }
    (we, wc)
}

#[test]
fn the_escape_share_splits_the_weight_between_the_rules_two_answers() {
    let mut t = trainer(&["train.rule_weight=1", "train.rule_escape_share=0.2"]);
    let view = t.learner.rule.expect("a rule view");
    assert_eq!(view.escape_share, 0.2);
    for _ in 0..3 {
        t.train_episode().unwrap();
    }
    let na = t.learner.dims.actions;
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
    let (mut both, mut one) = (0, 0);
    for _ in 0..40 {
        let batch = t.buffer.sample(8, 3, &mut rng).unwrap();
        for share in [0.2, 0.0, 1.0, 0.5] {
            let Some(sides) = rule_sides(
                &batch,
                &RuleView {
                    escape_share: share,
                    ..view
                },
            ) else {
                continue;
            };
            let (we, wc) = side_weights(&sides, na);
            let expect = match (sides.escapes, sides.chases) {
                // Both answers in the batch: the share and the rest.
                (e, c) if e > 0 && c > 0 => (share, 1.0 - share),
                // One: it keeps the whole weight unless its share is 0.
                (0, _) => (0.0, if share < 1.0 { 1.0 } else { 0.0 }),
                _ => (if share > 0.0 { 1.0 } else { 0.0 }, 0.0),
            };
            assert!(
                (we - expect.0).abs() < 1e-5 && (wc - expect.1).abs() < 1e-5,
                "share {share}, {} escapes, {} chases: {we}, {wc}",
                sides.escapes,
                sides.chases
            );
            // Within an answer the weight is spread evenly.
            for (ai, &w) in sides.weight.iter().enumerate().filter(|(_, &w)| w > 0.0) {
                let (total, count) = if sides.rule[ai * na + MacroAction::Escape.index()] {
                    (we, sides.escapes)
                } else {
                    (wc, sides.chases)
                };
                assert!((w - total / count as f32).abs() < 1e-6);
            }
            if share == 0.2 {
                if sides.escapes > 0 && sides.chases > 0 {
                    both += 1;
                } else {
                    one += 1;
                }
            }
        }
    }
    assert!(both > 0, "{both} batches with both answers, {one} with one");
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
    for bad in [
        "train.rule_weight=-1",
        "train.rule_margin=0",
        "train.rule_escape_share=1.5",
        "train.rule_escape_share=-0.1",
    ] {
        let key = bad.split('=').next().unwrap();
        assert!(refuse("ours", &[bad]).contains(key), "{bad}");
    }
}
