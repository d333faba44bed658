//! Targeted macro-actions (`macro_actions.targeted`, paper eq. 21): the targeted avail
//! mask in a scripted situation, a targeted chase following its own target rather
//! than the rule's, the end event "target no longer seen" checked against the world
//! over many random V8 episodes, and refused targeted decisions.

mod common;
use common::*;
use rand::{Rng, SeedableRng};
use swarm_sim::macro_action::{ends, targeted_action, Sight};
use swarm_sim::perception::row_order;
use swarm_sim::{scenario_from, Control, Env, EnvOptions, Layout, MacroAction, SimError};

#[test]
fn the_mask_offers_seen_enemies_and_engaged_seen_allies() {
    // Blue 0 at the origin; blue 1 beside it; red 0 at 6 m and red 1 at 9 m in view,
    // red 2 at 40 m out of view (rho_o = 15 m).
    let sc = scenario(open_map(100.0, 60.0), 3, &["macro_actions.targeted=true"]);
    let layout = Layout {
        blue: vec![
            pose(0.0, 0.0, 0.0),
            pose(0.0, 3.0, 0.0),
            pose(-30.0, 0.0, 0.0),
        ],
        red: vec![
            pose(6.0, 0.0, 3.1),
            pose(0.0, -9.0, 1.5),
            pose(40.0, 0.0, 3.1),
        ],
    };
    let mut env = env(&sc, Control::Agents, Control::Idle, &layout);
    let obs = env.observation().clone();
    let rows = 6;
    // Rows of blue 0: self, blue 1, blue 2, red 0, red 1, red 2. Nobody is engaged yet.
    assert_eq!(
        &obs.targets[..rows],
        &[false, false, false, true, true, false]
    );
    // Blue 1 chases red 1 (its row 4: self, blue 0, blue 2, red 0, red 1, red 2); blue
    // 0 escapes; blue 2 sees nobody and searches.
    let d = [
        Some(MacroAction::Escape),
        Some(MacroAction::Chase),
        Some(MacroAction::Search),
    ];
    let out = env.step_targeted(&d, &[None, Some(4), None]).unwrap();
    assert_eq!(
        env.world().robots[1].target,
        Some(4),
        "blue 1 follows red 1"
    );
    assert!(!out.ended[1]);
    // Blue 1 is now engaged and in view of blue 0, so blue 0 (deciding again only
    // when its escape ends) would be offered "support blue 1": row 1 of blue 0.
    let w = env.world();
    assert!(w.robots[1].engaged);
    assert_eq!(targeted_action(w, 0, 1), Some(MacroAction::Support));
    assert!(
        out.observation.targets[1],
        "support blue 1 is on blue 0's mask"
    );
    assert!(
        !out.observation.targets[2],
        "blue 2 is out of view of blue 0"
    );
}

#[test]
fn a_targeted_chase_follows_its_target_not_the_rules() {
    // The rule chases the weakest, then nearest, seen enemy: red 0 at 6 m. Targeting
    // red 1 (9 m) makes the subgoal red 1's position instead.
    let sc = scenario(open_map(100.0, 60.0), 2, &["macro_actions.targeted=true"]);
    let layout = Layout {
        blue: vec![pose(0.0, 0.0, 0.0), pose(-30.0, 0.0, 0.0)],
        red: vec![pose(6.0, 0.0, 3.1), pose(0.0, -9.0, 1.5)],
    };
    let mut plain = env(&sc, Control::Agents, Control::Idle, &layout);
    let mut targeted = plain.clone();
    let d = [Some(MacroAction::Chase), Some(MacroAction::Search)];
    plain.step(&d).unwrap();
    // Rows of blue 0: self, blue 1, red 0, red 1.
    targeted.step_targeted(&d, &[Some(3), None]).unwrap();
    let red = |e: &Env, j: usize| e.world().robots[j].p;
    assert_eq!(plain.world().robots[0].subgoal, red(&plain, 2));
    assert_eq!(targeted.world().robots[0].subgoal, red(&targeted, 3));
    assert_eq!(targeted.world().robots[0].target, Some(3));
}

/// Plays random targeted and plain decisions at V8 against the expert and checks,
/// every step, each agent's `ended` flag against the rules recomputed from the world:
/// a targeted chase ends exactly when its target is out of view, a targeted support
/// when its target is out of view or no longer engaged, plain actions as before.
#[test]
fn targeted_actions_end_exactly_when_the_target_is_lost() {
    let sc = scenario_from("v8", "paper", None, &["macro_actions.targeted=true".into()]).unwrap();
    let n = sc.n;
    let rows = 2 * n;
    let mut env = Env::new(sc.clone(), EnvOptions::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (mut targeted_ends, mut chases, mut supports) = (0, 0, 0);
    for e in 0..30 {
        let mut obs = env.reset(300 + e).unwrap();
        loop {
            let mut d = vec![None; n];
            let mut t = vec![None; n];
            for i in (0..n).filter(|&i| obs.must_decide[i]) {
                let offered: Vec<usize> =
                    (0..rows).filter(|&r| obs.targets[i * rows + r]).collect();
                if !offered.is_empty() && rng.random_bool(0.7) {
                    let r = offered[rng.random_range(0..offered.len())];
                    let j = row_order(env.world(), i).nth(r).unwrap();
                    d[i] = targeted_action(env.world(), i, j);
                    t[i] = Some(r);
                } else {
                    let avail: Vec<usize> = (0..4).filter(|&a| obs.avail[i][a]).collect();
                    d[i] = MacroAction::from_index(avail[rng.random_range(0..avail.len())]);
                }
            }
            let out = env.step_targeted(&d, &t).unwrap();
            let w = env.world();
            for i in (0..n).filter(|&i| w.robots[i].alive) {
                let r = &w.robots[i];
                let expected = match r.target {
                    Some(j) if r.macro_action == MacroAction::Chase => {
                        chases += 1;
                        !w.sees(i, j)
                    }
                    Some(j) => {
                        supports += 1;
                        !w.sees(i, j) || !w.robots[j].engaged
                    }
                    None => ends(r.macro_action, Sight::of(w, i)),
                };
                assert_eq!(
                    out.ended[i],
                    expected,
                    "episode {e} step {} agent {i}",
                    env.steps()
                );
                if expected && r.target.is_some() {
                    targeted_ends += 1;
                }
                if let Some(j) = r.target.filter(|&j| w.sees(i, j) && !out.ended[i]) {
                    // A running targeted action follows its target (its subgoal was set
                    // from the target's position before this step's motion).
                    let moved = (r.subgoal - w.robots[j].p).norm();
                    assert!(
                        moved <= 2.0 * sc.cfg.robot.v_max * sc.cfg.world.dt + 1e-3,
                        "{moved}"
                    );
                }
            }
            if out.done {
                break;
            }
            obs = out.observation;
        }
    }
    assert!(
        chases > 1000 && supports > 100,
        "{chases} chase and {supports} support steps"
    );
    assert!(targeted_ends > 100, "{targeted_ends} targeted ends");
}

#[test]
fn refused_targets_name_the_agent_and_the_row() {
    let sc = scenario(open_map(100.0, 60.0), 2, &["macro_actions.targeted=true"]);
    let layout = Layout {
        blue: vec![pose(0.0, 0.0, 0.0), pose(-30.0, 0.0, 0.0)],
        red: vec![pose(6.0, 0.0, 3.1), pose(40.0, 0.0, 1.5)],
    };
    let env0 = env(&sc, Control::Agents, Control::Idle, &layout);
    let d = [Some(MacroAction::Chase), Some(MacroAction::Search)];
    let refused = |targets: &[Option<usize>], d: &[Option<MacroAction>]| match env0
        .clone()
        .step_targeted(d, targets)
    {
        Err(SimError::Decision(m)) => m,
        other => panic!("expected a refusal, got {other:?}"),
    };
    // Red 1 (row 3) is out of view; row 9 does not exist; row 1 is an ally not engaged.
    assert!(refused(&[Some(3), None], &d).contains("agent 0: target row 3"));
    assert!(refused(&[Some(9), None], &d).contains("target row 9"));
    assert!(refused(&[Some(1), None], &d).contains("target row 1"));
    // An enemy row with an escape is not a targeted action.
    let escape = [Some(MacroAction::Escape), Some(MacroAction::Search)];
    assert!(refused(&[Some(2), None], &escape).contains("`escape`"));
    assert!(refused(&[Some(2)], &d).contains("expected 2 targets"));
    // With targeting off, any target is refused.
    let plain = scenario(open_map(100.0, 60.0), 2, &[]);
    let mut off = env(&plain, Control::Agents, Control::Idle, &layout);
    assert!(off.observation().targets.is_empty());
    match off.step_targeted(&d, &[Some(2), None]) {
        Err(SimError::Decision(m)) => assert!(m.contains("macro_actions.targeted")),
        other => panic!("{other:?}"),
    }
}
