//! Primitive timing (the SMARL baseline): the discrete command set stays inside the
//! command bounds, every live agent chooses a command every step, and a command moves
//! the robot as the dynamics say; macro decisions are refused under it.

use swarm_sim::config::Timing;
use swarm_sim::env::primitive_command;
use swarm_sim::{scenario_from, Env, EnvOptions};

fn primitive(extra: &[&str]) -> std::sync::Arc<swarm_sim::Scenario> {
    let mut sets = vec!["macro_actions.timing=primitive".to_string()];
    sets.extend(extra.iter().map(|s| s.to_string()));
    scenario_from("v4", "paper", None, &sets).unwrap()
}

#[test]
fn primitive_commands_respect_the_command_bounds() {
    for profile in ["paper", "seed"] {
        let cfg = swarm_sim::GameConfig::load(profile, &[]).unwrap();
        let count = cfg.macro_actions.primitive_count();
        assert_eq!(count, 15, "3 speeds x 5 turn rates");
        let mut seen = std::collections::HashSet::new();
        for k in 0..count {
            let c = primitive_command(&cfg, k).unwrap();
            assert!(
                c.v_bar >= 0.0 && c.v_bar <= cfg.robot.v_max,
                "{profile} {k}: {c:?}"
            );
            assert!(
                c.omega_bar.abs() <= cfg.robot.omega_max,
                "{profile} {k}: {c:?}"
            );
            seen.insert((c.v_bar.to_bits(), c.omega_bar.to_bits()));
        }
        assert_eq!(seen.len(), count, "distinct commands");
        assert!(primitive_command(&cfg, count).is_none());
        // The extremes are the bounds themselves.
        let last = primitive_command(&cfg, count - 1).unwrap();
        assert_eq!(
            (last.v_bar, last.omega_bar),
            (cfg.robot.v_max, cfg.robot.omega_max)
        );
    }
    // Levels outside [0, 1] (speeds) or [-1, 1] (turns) are refused by key.
    for bad in [
        "macro_actions.primitive_speeds=[0.0, 1.5]",
        "macro_actions.primitive_turns=[-2.0]",
    ] {
        let err = swarm_sim::GameConfig::load("paper", &[bad.to_string()]).unwrap_err();
        assert!(
            err.to_string().contains("macro_actions.primitive_"),
            "{bad}: {err}"
        );
    }
}

#[test]
fn every_live_agent_chooses_a_command_every_step() {
    let sc = primitive(&[]);
    assert_eq!(sc.cfg.macro_actions.timing, Timing::Primitive);
    let mut env = Env::new(sc.clone(), EnvOptions::default()).unwrap();
    let obs = env.reset(7).unwrap();
    assert!(obs.must_decide.iter().all(|d| *d));
    // Macro decisions are refused under primitive timing.
    assert!(env.step(&[None; 4]).is_err());
    // Full speed straight ahead for agent 0, standing still for the others.
    let p0 = env.world().robots[0].p;
    let fwd = env.world().robots[0].forward();
    let straight_full = 2 * 5 + 2; // speed level 1.0, turn level 0
    let stand = 2; // speed 0, turn 0
    let mut commands = vec![Some(stand); 4];
    commands[0] = Some(straight_full);
    let mut out = env.step_primitive(&commands).unwrap();
    for _ in 0..9 {
        assert!(out.ended.iter().all(|e| *e), "every command lasts one step");
        let alive: Vec<bool> = (0..4).map(|i| env.world().robots[i].alive).collect();
        assert_eq!(out.observation.must_decide, alive);
        out = env.step_primitive(&commands).unwrap();
    }
    let moved = env.world().robots[0].p - p0;
    assert!(moved.dot(&fwd) > 0.1, "agent 0 drove forward: {moved:?}");
    // Wrong inputs are refused.
    assert!(
        env.step_primitive(&[Some(0); 3]).is_err(),
        "one command per agent"
    );
    assert!(
        env.step_primitive(&[Some(99); 4]).is_err(),
        "command index in range"
    );
    assert!(
        env.step_primitive(&[None; 4]).is_err(),
        "live agents must choose"
    );
    // And an event-timed game refuses primitive commands.
    let sc = scenario_from("v4", "paper", None, &[]).unwrap();
    let mut env = Env::new(sc, EnvOptions::default()).unwrap();
    env.reset(7).unwrap();
    assert!(env.step_primitive(&[Some(0); 4]).is_err());
}
