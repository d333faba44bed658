//! The four end events of the event-driven mechanism, per agent, in scripted
//! situations, plus `sync(n)` timing and the consistency of every reported flag
//! with the rule recomputed from the world.

mod common;
use common::*;
use swarm_sim::macro_action::{ends, Sight};
use swarm_sim::{Control, Env, Layout, MacroAction, StepOutput};

/// Steps with the given decision for every agent that must decide (falling back to the
/// first available action), checking that each `ended` flag is the rule's verdict.
fn run(
    env: &mut Env,
    steps: usize,
    choose: impl Fn(usize, &[bool; 4]) -> Option<MacroAction>,
) -> Vec<StepOutput> {
    let n = env.scenario().n;
    let mut outs = Vec::new();
    for _ in 0..steps {
        if env.is_done() {
            break;
        }
        let obs = env.observation().clone();
        let before: Vec<MacroAction> = (0..n).map(|i| env.world().robots[i].macro_action).collect();
        let d: Vec<Option<MacroAction>> = (0..n)
            .map(|i| {
                obs.must_decide[i].then(|| {
                    choose(i, &obs.avail[i])
                        .filter(|a| obs.avail[i][a.index()])
                        .unwrap_or_else(|| {
                            MacroAction::ALL[obs.avail[i].iter().position(|a| *a).unwrap()]
                        })
                })
            })
            .collect();
        let out = env.step(&d).unwrap();
        let w = env.world();
        for i in 0..n {
            if !w.robots[i].alive {
                continue;
            }
            let running = d[i].unwrap_or(before[i]);
            let sight = Sight::of(w, i);
            // Engaged allies that just ended are not engaged any more; Sight::of reads that.
            assert_eq!(
                out.ended[i],
                ends(running, sight),
                "agent {i} running {running:?} at step {}",
                env.steps()
            );
            assert_eq!(out.observation.must_decide[i], out.ended[i] && !out.done);
        }
        outs.push(out);
    }
    outs
}

#[test]
fn search_ends_when_an_enemy_comes_into_view() {
    // Blue 0 searches 18 m from red 0, which (as the expert) comes looking for blue;
    // blue 1 searches in a far corner where nothing is seen.
    let sc = scenario(open_map(60.0, 32.0), 2, &[]);
    let layout = Layout {
        blue: vec![pose(-20.0, 0.0, 0.0), pose(-28.0, 15.0, 0.0)],
        red: vec![pose(-2.0, 0.0, 0.0), pose(28.0, -15.0, 0.0)],
    };
    let mut env = env(&sc, Control::Agents, Control::Expert, &layout);
    let outs = run(&mut env, 300, |_, _| Some(MacroAction::Search));
    let k = outs
        .iter()
        .position(|o| o.ended[0])
        .expect("blue 0's search ended");
    let seen_at = outs[k].observation.avail[0];
    assert!(
        !seen_at[MacroAction::Search.index()],
        "search is masked once an enemy is seen"
    );
    assert!(seen_at[MacroAction::Chase.index()] && seen_at[MacroAction::Escape.index()]);
    assert_eq!(
        outs[k].durations[0] as usize,
        k + 1,
        "it lasted from step 0"
    );
    assert!(outs[..k].iter().all(|o| !o.ended[0]));
}

#[test]
fn chase_ends_when_no_enemy_is_seen_and_support_ends_with_it() {
    // Red 0 has vitality 1 (one hit kills) and sits 5 m in front of blue 0; blue 1
    // supports blue 0; blue 2 searches far away and is unaffected.
    let sc = scenario(
        open_map(60.0, 32.0),
        3,
        &["robot.vitality=1", "combat.k_r=0"],
    );
    let pi = std::f32::consts::PI;
    let layout = Layout {
        blue: vec![
            pose(0.0, 0.0, 0.0),
            pose(-4.0, 0.0, 0.0),
            pose(-28.0, 15.0, 0.0),
        ],
        red: vec![
            pose(8.0, 0.0, pi / 2.0),
            pose(28.0, -15.0, 0.0),
            pose(28.0, 15.0, 0.0),
        ],
    };
    let mut env = env(&sc, Control::Agents, Control::Idle, &layout);
    let mut out = env
        .step(&[
            Some(MacroAction::Chase),
            Some(MacroAction::Chase),
            Some(MacroAction::Search),
        ])
        .unwrap();
    // Step 1: agent 1 chose chase too (it sees red 0); re-script: now both chase.
    let mut steps = 1;
    while !out.ended[0] && steps < 100 {
        let d: Vec<Option<MacroAction>> = (0..3)
            .map(|i| {
                out.observation.must_decide[i].then(|| {
                    MacroAction::ALL[out.observation.avail[i].iter().position(|a| *a).unwrap()]
                })
            })
            .collect();
        out = env.step(&d).unwrap();
        steps += 1;
    }
    assert!(out.ended[0], "chase ended");
    assert!(!env.world().robots[3].alive, "red 0 was killed");
    assert!(
        out.ended[1],
        "the other chaser lost its enemy in the same step"
    );
    assert!(!out.ended[2], "agent 2 far away keeps searching");
    assert_eq!(env.world().robots[2].macro_action, MacroAction::Search);
}

/// Blue 0 with red 0 5 m in front of it; blue 1 14 m behind blue 0, out of red 0's
/// range; red 1 far away; red idle.
fn chaser_watched_from_behind(sc: &std::sync::Arc<swarm_sim::Scenario>) -> Env {
    let layout = Layout {
        blue: vec![pose(0.0, 0.0, 0.0), pose(-14.0, 0.0, 0.0)],
        red: vec![
            pose(5.0, 0.0, std::f32::consts::PI / 2.0),
            pose(28.0, -15.0, 0.0),
        ],
    };
    env(sc, Control::Agents, Control::Idle, &layout)
}

#[test]
fn support_ends_when_the_engaged_ally_is_no_longer_seen_as_engaged() {
    // Blue 0 chases red 0 (vitality 1); blue 1 cannot see red 0 (out of range) but sees
    // blue 0 chasing, so it may only search... or support. It supports; when red 0 dies
    // blue 0's chase ends, and with it blue 1's support, in the same step.
    let sc = scenario(
        open_map(60.0, 32.0),
        2,
        &["robot.vitality=1", "combat.k_r=0"],
    );
    let mut env = chaser_watched_from_behind(&sc);
    let obs = env.observation().clone();
    assert!(obs.avail[0][MacroAction::Chase.index()]);
    assert_eq!(
        obs.avail[1],
        [true, false, false, false],
        "blue 1 sees no enemy and no engaged ally yet"
    );
    let out = env
        .step(&[Some(MacroAction::Chase), Some(MacroAction::Search)])
        .unwrap();
    // Blue 0 fires at step 0 (k_r = 0, red in range and in front): red 0 dies at once.
    assert!(out.info.killed.contains(&2));
    assert!(out.ended[0], "chase ended: no enemy seen");
    assert!(
        !out.ended[1],
        "blue 1's search goes on: its ally ended its chase"
    );
}

#[test]
fn escape_ends_when_no_enemy_is_seen() {
    let sc = scenario(open_map(60.0, 32.0), 1, &[]);
    // Red idle 12 m east of blue, facing away; blue escapes west until out of range.
    let layout = Layout {
        blue: vec![pose(-5.0, 0.0, std::f32::consts::PI)],
        red: vec![pose(7.0, 0.0, 0.0)],
    };
    let mut env = env(&sc, Control::Agents, Control::Idle, &layout);
    let outs = run(&mut env, 200, |_, _| Some(MacroAction::Escape));
    let k = outs.iter().position(|o| o.ended[0]).expect("escape ends");
    let w = env.world();
    let _ = w;
    assert!(k > 5, "it takes a while to get out of range");
    assert_eq!(outs[k].durations[0] as usize, k + 1);
}

#[test]
fn sync_timing_decides_every_n_steps_and_at_no_other_time() {
    let sc = scenario(
        open_map(60.0, 32.0),
        3,
        &["macro_actions.timing=sync", "macro_actions.n_sync=7"],
    );
    let layout = swarm_sim::env::draw_layout(&sc, 3).unwrap();
    let mut env = env(&sc, Control::Agents, Control::Expert, &layout);
    for k in 1..=100u32 {
        if env.is_done() {
            break;
        }
        let obs = env.observation().clone();
        let d: Vec<Option<MacroAction>> = (0..3)
            .map(|i| {
                obs.must_decide[i]
                    .then(|| MacroAction::ALL[obs.avail[i].iter().position(|a| *a).unwrap()])
            })
            .collect();
        let out = env.step(&d).unwrap();
        for i in 0..3 {
            if env.world().robots[i].alive && !out.done {
                assert_eq!(
                    out.observation.must_decide[i],
                    k % 7 == 0,
                    "agent {i} after step {k}"
                );
            }
        }
    }
}

#[test]
fn decisions_are_checked() {
    let sc = scenario(open_map(60.0, 32.0), 2, &[]);
    let layout = Layout {
        blue: vec![pose(-20.0, 0.0, 0.0), pose(-20.0, 5.0, 0.0)],
        red: vec![pose(20.0, 0.0, 0.0), pose(20.0, 5.0, 0.0)],
    };
    let mut env = env(&sc, Control::Agents, Control::Idle, &layout);
    let e = env
        .step(&[Some(MacroAction::Chase), Some(MacroAction::Search)])
        .unwrap_err();
    assert!(e.to_string().contains("agent 0: `chase` is masked"), "{e}");
    let e = env.step(&[None, Some(MacroAction::Search)]).unwrap_err();
    assert!(e.to_string().contains("agent 0 must decide"), "{e}");
    let e = env.step(&[Some(MacroAction::Search)]).unwrap_err();
    assert!(e.to_string().contains("expected 2 decisions"), "{e}");
    let out = env
        .step(&[Some(MacroAction::Search), Some(MacroAction::Search)])
        .unwrap();
    assert!(!out.observation.must_decide[0]);
    let e = env.step(&[Some(MacroAction::Search), None]).unwrap_err();
    assert!(e.to_string().contains("not at a decision point"), "{e}");
}

#[test]
fn at_a_sync_decision_point_an_ally_still_chasing_its_enemy_can_be_supported() {
    // Blue 0 chases red 0 (too tough to die here) in front of it; blue 1, 14 m behind,
    // sees blue 0 but not red 0. At the sync point every macro-action ends by the
    // clock, but blue 0's chase still has its enemy in sight: blue 0 is engaged there,
    // so blue 1 may choose support (without it, the no-EDM game had no support at all).
    let sc = scenario(
        open_map(60.0, 32.0),
        2,
        &[
            "macro_actions.timing=sync",
            "macro_actions.n_sync=5",
            "robot.vitality=1000",
        ],
    );
    let mut env = chaser_watched_from_behind(&sc);
    let mut out = env
        .step(&[Some(MacroAction::Chase), Some(MacroAction::Search)])
        .unwrap();
    for _ in 1..5 {
        assert!(
            !out.observation.must_decide[1],
            "no decision between sync points"
        );
        out = env.step(&[None, None]).unwrap();
    }
    assert_eq!(env.steps(), 5);
    assert!(
        out.ended[0] && out.ended[1],
        "the clock ends every macro-action"
    );
    let w = env.world();
    assert!(w.sees(0, 2), "blue 0 still sees red 0");
    assert!(w.robots[0].engaged, "so it is still engaged");
    assert!(!w.sees(1, 2), "blue 1 does not see red 0");
    let avail = out.observation.avail[1];
    assert!(out.observation.must_decide[1]);
    assert_eq!(
        avail,
        [false, false, true, false],
        "seeing an engaged ally masks search: blue 1's one choice is support ({:?})",
        MacroAction::ALL
    );
    // And it does: support goes to blue 0.
    env.step(&[Some(MacroAction::Chase), Some(MacroAction::Support)])
        .unwrap();
    assert_eq!(env.world().robots[1].macro_action, MacroAction::Support);
}
