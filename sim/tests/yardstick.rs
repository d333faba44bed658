//! The yardsticks of `swarm_sim::yardstick` checked against straightforward loops of
//! their own: always chase decides by its preference, the rule escapes exactly where
//! its condition holds, episodes are deterministic, the layouts are those of `swarm
//! eval`, and the winnable bound finds what the `winnable` example's search finds.

use std::sync::Arc;
use swarm_sim::batch::episode_seed;
use swarm_sim::rollout::{parse_preference, play_episode, preferred, random_valid, BlueKind};
use swarm_sim::yardstick::{
    bound, bound_layouts, bound_try, play_yardstick, protocol_seed, protocol_seeds, EarlyRule,
    LayoutBound, Tally, Yardstick, CHASE,
};
use swarm_sim::{
    scenario_from, Control, Env, EnvOptions, MacroAction, Observation, Outcome, Scenario, World,
};

fn v4() -> Arc<Scenario> {
    scenario_from("v4", "paper", None, &[]).unwrap()
}

fn env(sc: &Arc<Scenario>) -> Env {
    Env::new(sc.clone(), EnvOptions::default()).unwrap()
}

#[test]
fn protocol_seeds_are_the_layouts_of_swarm_eval() {
    // learn/src/eval.rs: episode e of batch b (0-based) plays episode_seed(S, b + 1, e).
    let (seed, episodes, batches) = (1000, 7, 3);
    let mut eval = Vec::new();
    for b in 0..batches {
        for e in 0..episodes {
            eval.push(episode_seed(seed, b + 1, e));
        }
    }
    assert_eq!(protocol_seeds(seed, episodes, batches), eval);
    for (k, s) in eval.iter().enumerate() {
        assert_eq!(protocol_seed(seed, episodes, k as u64), *s);
    }
}

#[test]
fn names_parse_and_unknown_names_list_the_valid_ones() {
    for y in [
        Yardstick::Random,
        Yardstick::Chase,
        Yardstick::Rule(EarlyRule::default()),
    ] {
        assert_eq!(Yardstick::parse(y.name()), Ok(y));
    }
    assert_eq!(
        EarlyRule::default(),
        EarlyRule {
            steps: 100,
            aim: 0.7
        }
    );
    let err = Yardstick::parse("greedy").unwrap_err();
    assert!(err.contains("`greedy`"), "{err}");
    for name in ["random", "chase", "rule"] {
        assert!(err.contains(name), "{err}");
    }
    assert_eq!(CHASE, parse_preference("3201").unwrap());
}

/// Steps `env` from `reset(seed)` to the end, checking every decision of `yardstick`
/// against `expected(world, step, agent, avail)`; returns the decisions taken.
fn check_decisions(
    env: &mut Env,
    yardstick: Yardstick,
    seed: u64,
    mut expected: impl FnMut(&World, u32, usize, &[bool; 4]) -> MacroAction,
) -> Vec<(u32, usize, MacroAction)> {
    let mut taken = Vec::new();
    let mut obs: Observation = env.reset(seed).unwrap();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    loop {
        let decisions = yardstick.decide(env, &obs, &mut rng);
        for (i, d) in decisions.iter().enumerate() {
            assert_eq!(d.is_some(), obs.must_decide[i]);
            if let Some(a) = *d {
                let want = expected(env.world(), env.steps(), i, &obs.avail[i]);
                assert_eq!(a, want, "seed {seed}, step {}, agent {i}", env.steps());
                taken.push((env.steps(), i, a));
            }
        }
        let out = env.step(&decisions).unwrap();
        if out.done {
            return taken;
        }
        obs = out.observation;
    }
}

#[test]
fn chase_decides_by_the_chase_preference_and_counts_its_decisions() {
    let sc = v4();
    let mut env = env(&sc);
    for seed in protocol_seeds(0, 3, 1) {
        let taken = check_decisions(&mut env, Yardstick::Chase, seed, |_, _, _, avail| {
            preferred(&CHASE, avail)
        });
        let ep = play_yardstick(&mut env, Yardstick::Chase, seed).unwrap();
        let mut counts = [0u64; 4];
        for (_, _, a) in &taken {
            counts[a.index()] += 1;
        }
        assert_eq!(ep.decisions, counts, "seed {seed}");
        assert!(ep.decisions[MacroAction::Chase.index()] > 0);
    }
}

#[test]
fn chase_and_random_play_the_episodes_of_the_rollout_players() {
    let sc = v4();
    let mut env = env(&sc);
    for seed in protocol_seeds(3, 4, 1) {
        for (y, blue) in [
            (Yardstick::Chase, BlueKind::Prefer(CHASE)),
            (Yardstick::Random, BlueKind::Random),
        ] {
            let ep = play_yardstick(&mut env, y, seed).unwrap();
            let (s, _) = play_episode(&sc, blue, 0, seed, false).unwrap();
            assert_eq!(
                (ep.outcome, ep.ret, ep.steps),
                (s.outcome, s.ret, s.steps),
                "{} on seed {seed}",
                y.name()
            );
            assert_eq!(ep.deaths, sc.n - s.blue_alive);
            assert_eq!(ep.kills, sc.n - s.red_alive);
        }
    }
}

/// The cosine of agent `i`'s heading towards its nearest seen enemy, by a loop of its
/// own over the red robots (the `distill` example's `aim`; 0 when none is seen).
fn aim(world: &World, i: usize) -> f32 {
    let n = world.scenario.n;
    let me = &world.robots[i];
    let mut best = (f32::INFINITY, 0.0);
    for j in n..2 * n {
        if world.sees(i, j) {
            let to = world.robots[j].p - me.p;
            let d = to.norm();
            if d < best.0 {
                best = (d, me.forward().dot(&(to / d)));
            }
        }
    }
    best.1
}

/// Checks every decision of `rule` on 20 protocol layouts against the condition
/// "escape available, step <= steps, aim > aim" written out here; returns how often
/// it escaped, chased while facing an enemy after `steps`, and chased while not
/// facing one within `steps`, escape being available in both.
fn check_rule(rule: EarlyRule, steps: u32, min_aim: f32) -> (usize, usize, usize) {
    let sc = v4();
    let mut env = env(&sc);
    let (mut escapes, mut facing_late, mut early_not_facing) = (0, 0, 0);
    for seed in protocol_seeds(0, 10, 2) {
        check_decisions(
            &mut env,
            Yardstick::Rule(rule),
            seed,
            |world, step, i, avail| {
                let can_escape = avail[MacroAction::Escape.index()];
                let a = aim(world, i);
                if can_escape && step <= steps && a > min_aim {
                    escapes += 1;
                    MacroAction::Escape
                } else {
                    facing_late += usize::from(can_escape && step > steps && a > min_aim);
                    early_not_facing += usize::from(can_escape && step <= steps && a <= min_aim);
                    preferred(&CHASE, avail)
                }
            },
        );
    }
    (escapes, facing_late, early_not_facing)
}

#[test]
fn the_rule_escapes_exactly_where_its_condition_holds() {
    // The default rule: both sides of both parts of its condition occur.
    let (escapes, facing_late, early_not_facing) = check_rule(EarlyRule::default(), 100, 0.7);
    assert!(escapes > 0, "the rule never escaped");
    assert!(facing_late > 0, "no late decision facing an enemy");
    assert!(
        early_not_facing > 0,
        "no early decision not facing an enemy"
    );
    // Other parameters move the condition with them.
    for (steps, aim) in [(90, 0.3), (250, -0.3), (200, 0.9)] {
        let (escapes, facing_late, early_not_facing) =
            check_rule(EarlyRule { steps, aim }, steps, aim);
        assert!(escapes > 0, "steps {steps}, aim {aim}: never escaped");
        assert!(
            facing_late + early_not_facing > 0,
            "steps {steps}, aim {aim}: always escaped"
        );
    }
}

/// The rule read from an agent's observation (`perception.obs_time`) decides as the
/// rule on the world at every decision of 10 V8 episodes, with and without the reload
/// feature before the time feature.
#[test]
fn the_rule_read_from_the_observation_is_the_rule_on_the_world() {
    let rule = EarlyRule::default();
    for (sets, time_feature) in [
        (vec!["perception.obs_time=true".to_string()], 8),
        (
            vec![
                "perception.obs_time=true".to_string(),
                "perception.obs_reload=true".to_string(),
            ],
            9,
        ),
    ] {
        let sc = scenario_from("v8", "paper", None, &sets).unwrap();
        let mut env = env(&sc);
        let (nf, rows) = (env.obs_features(), 2 * sc.n);
        assert_eq!(nf, time_feature + 1);
        let k = sc.cfg.world.episode_steps;
        let (mut escapes, mut chases) = (0, 0);
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        for seed in protocol_seeds(0, 10, 1) {
            let mut obs = env.reset(seed).unwrap();
            loop {
                for i in (0..sc.n).filter(|&i| obs.must_decide[i]) {
                    let world = env.world();
                    let want = rule.escapes(env.steps(), aim(world, i));
                    let o = &obs.obs[i * rows * nf..(i + 1) * rows * nf];
                    let got = rule.escapes_observed(o, nf, time_feature, k);
                    assert_eq!(got, want, "seed {seed}, step {}, agent {i}", env.steps());
                    *if want { &mut escapes } else { &mut chases } += 1;
                }
                let decisions = Yardstick::Rule(rule).decide(&env, &obs, &mut rng);
                let out = env.step(&decisions).unwrap();
                if out.done {
                    break;
                }
                obs = out.observation;
            }
        }
        assert!(
            escapes > 0 && chases > 0,
            "{escapes} escapes, {chases} chases"
        );
    }
}

#[test]
fn a_rule_that_never_holds_is_always_chase() {
    let sc = v4();
    let mut env = env(&sc);
    // A cosine is never above 1.
    let never = Yardstick::Rule(EarlyRule {
        steps: 100,
        aim: 1.0,
    });
    for seed in protocol_seeds(0, 5, 1) {
        let mut a = play_yardstick(&mut env, never, seed).unwrap();
        let b = play_yardstick(&mut env, Yardstick::Chase, seed).unwrap();
        assert_eq!(a.decisions[MacroAction::Escape.index()], 0);
        a.decisions = b.decisions;
        assert_eq!(a, b, "seed {seed}");
    }
}

#[test]
fn yardstick_episodes_are_deterministic_and_can_be_recorded() {
    let sc = v4();
    let opts = EnvOptions {
        record: true,
        ..EnvOptions::default()
    };
    let mut env = Env::new(sc.clone(), opts).unwrap();
    let mut fresh = Env::new(sc.clone(), EnvOptions::default()).unwrap();
    let mut random_returns = Vec::new();
    for seed in protocol_seeds(7, 3, 1) {
        for y in ["random", "chase", "rule"].map(|n| Yardstick::parse(n).unwrap()) {
            let a = play_yardstick(&mut env, y, seed).unwrap();
            let rec = env
                .take_recording()
                .expect("a recording env keeps the episode");
            assert_eq!(rec.seed, seed);
            assert_eq!(rec.frames.len() as u32, a.steps + 1);
            let b = play_yardstick(&mut fresh, y, seed).unwrap();
            assert_eq!(a, b, "{} on seed {seed}", y.name());
            assert!(fresh.take_recording().is_none());
            if y == Yardstick::Random {
                random_returns.push(a.ret);
            }
        }
    }
    // Random is seeded per episode: different layouts, different play.
    assert!(random_returns.windows(2).any(|w| w[0] != w[1]));
    let expert_blue = EnvOptions {
        blue: Control::Expert,
        ..EnvOptions::default()
    };
    let mut expert = Env::new(sc, expert_blue).unwrap();
    let err = play_yardstick(&mut expert, Yardstick::Chase, 1).unwrap_err();
    assert!(err.to_string().contains("Control::Agents"), "{err}");
}

/// Try `t` of the `winnable` example, as it was written there: a fresh env, always
/// chase mixed with random valid macro-actions at the share of try t.
fn example_attempt(sc: &Arc<Scenario>, seed: u64, t: u64) -> Outcome {
    use rand::{Rng, SeedableRng};
    const MIX: [f64; 6] = [0.05, 0.1, 0.2, 0.35, 0.5, 1.0];
    let p = if t == 0 {
        0.0
    } else {
        MIX[(t - 1) as usize % MIX.len()]
    };
    let mut rng =
        rand_chacha::ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ t);
    let mut env = env(sc);
    let mut obs = env.reset(seed).unwrap();
    loop {
        let decisions: Vec<Option<MacroAction>> = (0..obs.must_decide.len())
            .map(|i| {
                obs.must_decide[i].then(|| {
                    if p > 0.0 && rng.random_bool(p) {
                        random_valid(&obs.avail[i], &mut rng)
                    } else {
                        preferred(&CHASE, &obs.avail[i])
                    }
                })
            })
            .collect();
        let out = env.step(&decisions).unwrap();
        if out.done {
            return out.outcome.unwrap();
        }
        obs = out.observation;
    }
}

#[test]
fn the_bound_finds_the_first_winning_try_of_the_winnable_search() {
    let sc = v4();
    let tries = 20;
    let seeds = protocol_seeds(0, 5, 1);
    let mut expected = Vec::new();
    for &seed in &seeds {
        let outcomes: Vec<Outcome> = (0..tries).map(|t| example_attempt(&sc, seed, t)).collect();
        let win = outcomes.iter().position(|o| *o == Outcome::Win);
        // Tries stop at the first win, so a draw counts only before it.
        let draw = outcomes[..win.map_or(outcomes.len(), |w| w + 1)]
            .iter()
            .position(|o| *o != Outcome::Loss);
        expected.push(LayoutBound {
            win: win.map(|t| t as u64),
            draw: draw.map(|t| t as u64),
        });
    }
    let mut env = env(&sc);
    for (&seed, want) in seeds.iter().zip(&expected) {
        assert_eq!(bound(&mut env, seed, tries).unwrap(), *want, "seed {seed}");
        assert_eq!(
            bound_try(&mut env, seed, 0).unwrap(),
            play_yardstick(&mut env, Yardstick::Chase, seed)
                .unwrap()
                .outcome,
            "try 0 is always chase"
        );
    }
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let all = bound_layouts(&env, &seeds, tries, |_| {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(all, expected, "in the order of the seeds");
    assert_eq!(calls.into_inner(), seeds.len());
    // No layout always chase wins is lost by the bound, whose try 0 is always chase.
    let chase: Tally = seeds
        .iter()
        .map(|&s| {
            play_yardstick(&mut env, Yardstick::Chase, s)
                .unwrap()
                .outcome
        })
        .collect();
    let best: Tally = all.iter().map(LayoutBound::best).collect();
    assert!(best.wins >= chase.wins, "{best:?} vs chase {chase:?}");
    assert_eq!(best.total(), seeds.len() as u64);
}

#[test]
fn tallies_count_outcomes() {
    let t: Tally = [Outcome::Win, Outcome::Loss, Outcome::Win, Outcome::Draw]
        .into_iter()
        .collect();
    assert_eq!(
        t,
        Tally {
            wins: 2,
            draws: 1,
            losses: 1
        }
    );
    assert_eq!(t.win_share(), 0.5);
    assert_eq!(Tally::default().win_share(), 0.0);
}
