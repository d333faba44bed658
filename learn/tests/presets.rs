//! Every preset of the component table trains: two short episodes at V4 with its own
//! networks, experience and timing, and its resolved config reports exactly its row.

use burn::prelude::*;
use swarm_learn::config::{Actor, Components, Experience, Mixer, Timing, PRESETS};
use swarm_learn::nets::{ActorNet, MixerNet};
use swarm_learn::{RunSpec, Trainer};

mod common;
use common::tiny;

fn row(t: Timing, e: Experience, a: Actor, m: Mixer) -> Components {
    Components {
        timing: t,
        experience: e,
        actor: a,
        mixer: m,
    }
}

#[test]
fn the_presets_are_learning_mds_rows() {
    use Actor as A;
    use Experience as E;
    use Mixer as M;
    use Timing as T;
    let expected = [
        (
            "ours",
            row(T::Event, E::Ess, A::Transformer, M::Transformer),
        ),
        ("smarl", row(T::Primitive, E::PerStep, A::MlpGru, M::Qmix)),
        ("fc_hmarl", row(T::Event, E::Ess, A::None, M::Central)),
        ("fd_hmarl", row(T::Event, E::PerAgent, A::MlpGru, M::None)),
        ("ctde_hmarl", row(T::Event, E::Ess, A::MlpGru, M::Qmix)),
        (
            "no_edm",
            row(T::Sync, E::Ess, A::Transformer, M::Transformer),
        ),
        (
            "no_ess",
            row(T::Event, E::PerStep, A::Transformer, M::Transformer),
        ),
        ("no_ta", row(T::Event, E::Ess, A::MlpGru, M::Transformer)),
        ("no_tc", row(T::Event, E::Ess, A::Transformer, M::Qmix)),
    ];
    assert_eq!(PRESETS.len(), expected.len());
    for ((name, c), (want_name, want)) in PRESETS.iter().zip(expected) {
        assert_eq!((*name, *c), (want_name, want));
    }
}

#[test]
fn every_preset_trains_two_episodes_at_v4_with_its_own_components() {
    for (name, components) in PRESETS {
        let sets = tiny(&[
            "train.episodes=2",
            "train.eval_every=1",
            "train.eval_episodes=2",
        ]);
        let spec = RunSpec::new(name, "v4", "paper", 3, &sets).unwrap();
        assert_eq!(spec.learn.method, *components, "{name}");
        assert_eq!(
            swarm_learn::config::component_name(&spec.game.macro_actions.timing),
            components.timing.game_name(),
            "{name}: the game runs the method's timing"
        );
        let mut t = Trainer::new(spec, &Device::flex()).unwrap();
        let actor_ok = matches!(
            (&t.learner.nets.actor, components.actor),
            (ActorNet::Transformer(_), Actor::Transformer)
                | (ActorNet::MlpGru(_), Actor::MlpGru)
                | (ActorNet::Central(_), Actor::None)
        );
        assert!(actor_ok, "{name}: actor network");
        let mixer_ok = matches!(
            (&t.learner.nets.mixer, components.mixer),
            (Some(MixerNet::Transformer(_)), Mixer::Transformer)
                | (Some(MixerNet::Qmix(_)), Mixer::Qmix)
                | (None, Mixer::None | Mixer::Central)
        );
        assert!(mixer_ok, "{name}: mixer network");
        let mut losses = 0;
        while !t.is_finished() {
            let m = t.train_episode().unwrap();
            assert!(m.decisions > 0, "{name}: blue decided");
            if let Some(l) = m.loss {
                assert!(l.is_finite(), "{name}: loss {l}");
                losses += 1;
            }
            let eval = m.eval.expect("an evaluation every episode");
            assert_eq!(eval.episodes, 2);
        }
        assert!(losses >= 1, "{name}: it trained");
        assert!(t.learner.updates > 0, "{name}");
        // The buffer holds the method's kind of experience.
        let ep = t.buffer.episodes().next().expect("an episode");
        let n = ep.points[0].actions.len();
        match components.experience {
            Experience::PerAgent => assert_eq!(n, 1, "{name}: one agent's transitions"),
            _ => assert_eq!(n, 4, "{name}: joint transitions"),
        }
        if components.experience == Experience::PerStep {
            let steps: u32 = ep.points.iter().map(|p| p.tau).sum();
            assert_eq!(ep.points.len() as u32, steps, "{name}: a point every step");
        }
        let actions = ep.points[0].avail.len() / n;
        let want = if components.timing == Timing::Primitive {
            15
        } else {
            4
        };
        assert_eq!(actions, want, "{name}: actions per agent");
    }
}

#[test]
fn rows_that_make_no_method_are_refused_by_key() {
    let bad = [
        ("method.actor=none", "method.actor"),
        ("method.mixer=central", "method.actor"),
        ("method.experience=per_agent", "method.mixer"),
    ];
    for (set, key) in bad {
        let err = RunSpec::new("ours", "v4", "paper", 0, &[set.to_string()])
            .err()
            .unwrap_or_else(|| panic!("{set} was accepted"));
        assert!(err.to_string().contains(key), "{set}: {err}");
        assert!(err.is_input());
    }
    // A new row is a config change: independent MLP-GRU learners on ESS transitions.
    let spec = RunSpec::new(
        "ours",
        "v4",
        "paper",
        0,
        &["method.actor=mlp_gru".into(), "method.mixer=none".into()],
    )
    .unwrap();
    assert_eq!(spec.learn.method.preset(), None);
    assert_eq!(spec.learn.method.mixer, Mixer::None);
}
